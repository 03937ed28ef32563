//! `outcomes.json`: what a study directory keeps besides its report, so that the shards of a
//! study run as independent jobs can be merged into the study they are parts of
//! (`beeline experiment merge DIRS…`): the study's definition and every flight's outcome. The
//! merged outcomes are put in the order the whole study would have produced them, so its
//! `results.json`, report and figures are the unsharded study's.

use serde::{Deserialize, Serialize};

use sim::scenario::Scenario;
use sim::trim::TrimPlan;

use crate::population::Population;
use crate::shard::Shard;
use crate::{Experiment, Outcomes};

/// The file's name in a study directory.
pub const FILE_NAME: &str = "outcomes.json";

/// One protocol as defined for the study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProtocolDefinition {
    /// `hover` or `circle`.
    pub name: String,
    /// Runs per configuration.
    pub runs: usize,
    /// Measured window, s.
    pub mission_s: f64,
}

/// Everything that defines a study's flights (not where or how fast they were flown).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyDefinition {
    /// `paper` or `robustness`.
    pub study: String,
    /// Scenario name or file, as given.
    pub scenario_name: String,
    /// The resolved scenario.
    pub scenario: Scenario,
    /// Base seed.
    pub seed: u64,
    /// The protocols flown.
    pub protocols: Vec<ProtocolDefinition>,
    /// The configurations, by key (`mrac+ekf`, …).
    pub modes: Vec<String>,
    /// `key=value` flight-parameter overrides.
    pub param_overrides: Vec<String>,
    /// The hover trim (`None`: untrimmed).
    pub trim: Option<TrimPlan>,
    /// The robustness study's vehicle population.
    pub population: Option<Population>,
    /// The shard this directory holds.
    pub shard: Shard,
}

/// The contents of `outcomes.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedStudy {
    /// What was flown.
    pub definition: StudyDefinition,
    /// How every flight went.
    pub outcomes: Outcomes,
}

impl StudyDefinition {
    /// The definition of `experiment`, a study of the kind `study`.
    #[must_use]
    pub fn of(study: &str, experiment: &Experiment) -> Self {
        Self {
            study: study.to_owned(),
            scenario_name: experiment.scenario_name.clone(),
            scenario: experiment.scenario,
            seed: experiment.seed,
            protocols: experiment
                .protocols
                .iter()
                .map(|p| ProtocolDefinition {
                    name: p.name.to_owned(),
                    runs: p.runs,
                    mission_s: p.mission_s,
                })
                .collect(),
            modes: experiment
                .modes
                .iter()
                .map(|m| m.key().to_owned())
                .collect(),
            param_overrides: experiment.param_overrides.clone(),
            trim: experiment.trim,
            population: experiment.population,
            shard: experiment.shard,
        }
    }
}

/// Why shards could not be merged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MergeError {
    /// Nothing to merge.
    #[error("no study directories given")]
    Empty,
    /// Two directories hold different studies.
    #[error("{0} is not a shard of the same study as the first directory: {1} differs")]
    DifferentStudy(String, &'static str),
    /// The shards do not make the whole study.
    #[error(
        "the shards given are {given}; a whole study of {count} shards needs each of 1..{count} once"
    )]
    Incomplete {
        /// The shards found, `K/N` joined.
        given: String,
        /// N.
        count: u64,
    },
}

/// Merges the shards `parts` (each with the name of its directory, for errors) into the whole
/// study's definition and outcomes, in the whole study's job order (`modes` gives the
/// configurations' order).
///
/// # Errors
/// [`MergeError`] when the parts are not the shards 1..N of one study.
pub fn merge(parts: &[(String, SavedStudy)]) -> Result<SavedStudy, MergeError> {
    let ((_, first), rest) = parts.split_first().ok_or(MergeError::Empty)?;
    let count = first.definition.shard.count;
    let whole = |d: &StudyDefinition| StudyDefinition {
        shard: Shard::WHOLE,
        ..d.clone()
    };
    let study = whole(&first.definition);
    for (name, part) in rest {
        if whole(&part.definition) != study {
            return Err(MergeError::DifferentStudy(
                name.clone(),
                first_difference(&study, &part.definition),
            ));
        }
    }
    let mut indices: Vec<u64> = parts
        .iter()
        .map(|(_, p)| p.definition.shard.index)
        .collect();
    indices.sort_unstable();
    // As many shards as there are parts, numbered 1..=count (a count the parts cannot reach
    // is incomplete, whatever it says).
    let complete = parts.iter().all(|(_, p)| p.definition.shard.count == count)
        && usize::try_from(count).is_ok_and(|n| n == parts.len())
        && indices.iter().copied().eq(1..=count);
    if !complete {
        return Err(MergeError::Incomplete {
            given: parts
                .iter()
                .map(|(_, p)| p.definition.shard.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            count,
        });
    }
    let mut outcomes = Outcomes::default();
    for (_, part) in parts {
        outcomes.runs.extend(part.outcomes.runs.iter().cloned());
        outcomes
            .failures
            .extend(part.outcomes.failures.iter().cloned());
    }
    let mode_index = |key: &str| study.modes.iter().position(|m| m == key);
    outcomes
        .runs
        .sort_by_key(|r| (r.protocol, r.run, mode_index(r.mode.key())));
    outcomes
        .failures
        .sort_by_key(|f| (f.protocol, f.run, mode_index(f.mode.key())));
    Ok(SavedStudy {
        definition: study,
        outcomes,
    })
}

/// The first field in which `other` differs from the whole study `study` (shard aside).
fn first_difference(study: &StudyDefinition, other: &StudyDefinition) -> &'static str {
    if study.study != other.study {
        "the study"
    } else if study.scenario != other.scenario {
        "the scenario"
    } else if study.seed != other.seed {
        "the seed"
    } else if study.protocols != other.protocols {
        "the protocols (runs, seconds)"
    } else if study.modes != other.modes {
        "the configurations"
    } else if study.param_overrides != other.param_overrides {
        "the parameter overrides"
    } else if study.trim != other.trim {
        "the trim"
    } else if study.population != other.population {
        "the population"
    } else {
        "the scenario name"
    }
}
