//! The operator's forms: a trajectory editor in cm and degrees (SI inside, cm and degrees only at
//! this edge), and the gains editor generated from the parameter schema, with pending edits,
//! Apply/Revert and the server's rejection next to each field.

use std::collections::BTreeMap;

use controller::math::Vec3;
use controller::trajectory::Waypoint;
use protocol::{ParamError, ParamSchemaEntry, ParamValue, Trajectory};

/// Which trajectory the editor builds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrajectoryKind {
    /// Hold a point.
    Hover,
    /// Horizontal circle.
    Circle,
    /// Figure-eight.
    FigureEight,
    /// Timed waypoints.
    Waypoints,
}

/// The trajectory editor's fields (lengths in cm, angles in degrees, rates in rad/s).
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryForm {
    /// Which shape.
    pub kind: TrajectoryKind,
    /// Hover point or centre, cm.
    pub center_cm: [f64; 3],
    /// Circle radius, cm.
    pub radius_cm: f64,
    /// Angular rate, rad/s.
    pub rate_rad_s: f64,
    /// Figure-eight half-widths, cm.
    pub amplitude_cm: [f64; 2],
    /// Heading, degrees.
    pub yaw_deg: f64,
    /// Waypoints as lines `t_s x_cm y_cm z_cm [yaw_deg]`.
    pub waypoints: String,
    /// The operator has changed a field since the form last showed what is in force: until
    /// then the form follows the trajectory in force, whoever sets it.
    pub edited: bool,
}

impl Default for TrajectoryForm {
    fn default() -> Self {
        Self {
            kind: TrajectoryKind::Hover,
            center_cm: [0.0, 0.0, 10.0],
            radius_cm: 10.0,
            rate_rad_s: 1.0,
            amplitude_cm: [10.0, 5.0],
            yaw_deg: 0.0,
            waypoints: "0 0 0 10\n5 10 0 10\n10 10 10 12\n15 0 0 10".to_owned(),
            edited: false,
        }
    }
}

fn cm3(v: [f64; 3]) -> Vec3 {
    Vec3::new(v[0], v[1], v[2]) * 0.01
}

impl TrajectoryForm {
    /// Shows `t` (the trajectory in force) unless the operator is editing; the fields of the
    /// other shapes keep their values. A trajectory the form cannot edit (a transfer) leaves it.
    pub fn follow(&mut self, t: &Trajectory) {
        if self.edited {
            return;
        }
        let cm = |v: &Vec3| [v.x * 100.0, v.y * 100.0, v.z * 100.0];
        match t {
            Trajectory::Hover {
                position_m,
                yaw_rad,
            } => {
                self.kind = TrajectoryKind::Hover;
                self.center_cm = cm(position_m);
                self.yaw_deg = yaw_rad.to_degrees();
            }
            Trajectory::Circle {
                center_m,
                radius_m,
                rate_rad_s,
                yaw_rad,
                ..
            } => {
                self.kind = TrajectoryKind::Circle;
                self.center_cm = cm(center_m);
                self.radius_cm = radius_m * 100.0;
                self.rate_rad_s = *rate_rad_s;
                self.yaw_deg = yaw_rad.to_degrees();
            }
            Trajectory::FigureEight {
                center_m,
                amplitude_x_m,
                amplitude_y_m,
                rate_rad_s,
                yaw_rad,
            } => {
                self.kind = TrajectoryKind::FigureEight;
                self.center_cm = cm(center_m);
                self.amplitude_cm = [amplitude_x_m * 100.0, amplitude_y_m * 100.0];
                self.rate_rad_s = *rate_rad_s;
                self.yaw_deg = yaw_rad.to_degrees();
            }
            Trajectory::Waypoints { points } => {
                self.kind = TrajectoryKind::Waypoints;
                self.waypoints = points
                    .iter()
                    .map(|p| {
                        let [x, y, z] = cm(&p.position_m);
                        format!("{} {x} {y} {z} {}", p.time_s, p.yaw_rad.to_degrees())
                    })
                    .collect::<Vec<_>>()
                    .join("\n");
            }
            _ => {}
        }
    }

    /// The trajectory in SI units; the server validates it against the geofence and limits.
    ///
    /// # Errors
    /// A waypoint line that does not parse, naming the line.
    pub fn to_trajectory(&self) -> Result<Trajectory, String> {
        let yaw_rad = self.yaw_deg.to_radians();
        Ok(match self.kind {
            TrajectoryKind::Hover => Trajectory::Hover {
                position_m: cm3(self.center_cm),
                yaw_rad,
            },
            TrajectoryKind::Circle => Trajectory::Circle {
                center_m: cm3(self.center_cm),
                radius_m: self.radius_cm * 0.01,
                rate_rad_s: self.rate_rad_s,
                phase_rad: 0.0,
                yaw_rad,
            },
            TrajectoryKind::FigureEight => Trajectory::FigureEight {
                center_m: cm3(self.center_cm),
                amplitude_x_m: self.amplitude_cm[0] * 0.01,
                amplitude_y_m: self.amplitude_cm[1] * 0.01,
                rate_rad_s: self.rate_rad_s,
                yaw_rad,
            },
            TrajectoryKind::Waypoints => Trajectory::Waypoints {
                points: self.parse_waypoints()?,
            },
        })
    }

    fn parse_waypoints(&self) -> Result<Vec<Waypoint>, String> {
        let mut points = Vec::new();
        for (n, line) in self.waypoints.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let numbers: Result<Vec<f64>, _> = line.split_whitespace().map(str::parse).collect();
            let numbers = numbers.map_err(|e| format!("waypoint line {}: {e}", n + 1))?;
            let [t, x, y, z, rest @ ..] = numbers.as_slice() else {
                return Err(format!(
                    "waypoint line {}: needs `t_s x_cm y_cm z_cm [yaw_deg]`",
                    n + 1
                ));
            };
            if rest.len() > 1 {
                return Err(format!("waypoint line {}: at most 5 numbers", n + 1));
            }
            points.push(Waypoint {
                time_s: *t,
                position_m: cm3([*x, *y, *z]),
                yaw_rad: rest.first().copied().unwrap_or(0.0).to_radians(),
            });
        }
        if points.is_empty() {
            return Err("give at least one waypoint".to_owned());
        }
        Ok(points)
    }
}

/// The gains editor: text being edited per key, and the server's last rejection per key.
#[derive(Debug, Clone, Default)]
pub struct ParamForm {
    /// Edited text by key (absent: not edited).
    pub edits: BTreeMap<String, String>,
    /// The server's (or the parser's) reason per key.
    pub errors: BTreeMap<String, String>,
}

/// The text shown for a value.
#[must_use]
pub fn display(value: &ParamValue) -> String {
    match value {
        ParamValue::Number(x) => format!("{x}"),
        ParamValue::Bool(b) => b.to_string(),
        ParamValue::Text(s) => s.clone(),
    }
}

/// Parses `text` as a value of `entry`'s type (bounds are the server's to check).
///
/// # Errors
/// Text that is not a number, a boolean or one of the choices.
pub fn parse_value(entry: &ParamSchemaEntry, text: &str) -> Result<ParamValue, String> {
    let t = text.trim();
    match entry.kind.as_str() {
        "bool" => match t {
            "true" | "1" | "on" => Ok(ParamValue::Bool(true)),
            "false" | "0" | "off" => Ok(ParamValue::Bool(false)),
            _ => Err(format!("{t:?} is not true or false")),
        },
        "choice" => {
            if entry.choices.iter().any(|c| c == t) {
                Ok(ParamValue::Text(t.to_owned()))
            } else {
                Err(format!("{t:?} is not one of {}", entry.choices.join(", ")))
            }
        }
        _ => t
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .map(ParamValue::Number)
            .ok_or_else(|| format!("{t:?} is not a finite number")),
    }
}

impl ParamForm {
    /// True when `key` has an edit that differs from `current`.
    #[must_use]
    pub fn is_pending(&self, key: &str, current: Option<&ParamValue>) -> bool {
        self.edits
            .get(key)
            .is_some_and(|t| current.is_none_or(|v| display(v) != *t))
    }

    /// The batch to send: every pending edit parsed; parse failures become field errors and
    /// the batch is `None` then (nothing half-sent).
    pub fn batch(
        &mut self,
        schema: &[ParamSchemaEntry],
        current: &BTreeMap<String, ParamValue>,
    ) -> Option<BTreeMap<String, ParamValue>> {
        self.errors.clear();
        let mut batch = BTreeMap::new();
        for (key, text) in &self.edits {
            if !self.is_pending(key, current.get(key)) {
                continue;
            }
            let Some(entry) = schema.iter().find(|e| &e.key == key) else {
                self.errors
                    .insert(key.clone(), "unknown parameter".to_owned());
                continue;
            };
            match parse_value(entry, text) {
                Ok(v) => {
                    batch.insert(key.clone(), v);
                }
                Err(e) => {
                    self.errors.insert(key.clone(), e);
                }
            }
        }
        (self.errors.is_empty() && !batch.is_empty()).then_some(batch)
    }

    /// The server applied the batch: the edits are done.
    pub fn applied(&mut self, keys: &[String]) {
        for k in keys {
            self.edits.remove(k);
            self.errors.remove(k);
        }
    }

    /// The server refused the batch: each detail lands next to its field (the edits stay).
    pub fn refused(&mut self, details: &[ParamError], message: &str) {
        for d in details {
            let bound = match (d.min, d.max) {
                (Some(lo), Some(hi)) => format!(" [{lo}, {hi}]"),
                _ => String::new(),
            };
            self.errors
                .insert(d.key.clone(), format!("{}{bound}", d.reason));
        }
        if details.is_empty() {
            self.errors.insert(String::new(), message.to_owned());
        }
    }

    /// Drops every edit.
    pub fn revert(&mut self) {
        self.edits.clear();
        self.errors.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schema() -> Vec<ParamSchemaEntry> {
        ParamSchemaEntry::all()
    }

    #[test]
    fn the_trajectory_form_follows_what_is_in_force_until_the_operator_edits_it() {
        let close = |a: &Trajectory, b: &Trajectory| {
            a.kind() == b.kind()
                && [0.0, 0.7, 3.1].iter().all(|&t| {
                    let (p, q) = (a.sample(t), b.sample(t));
                    (p.position_m - q.position_m).norm() < 1e-12
                        && (p.yaw_rad - q.yaw_rad).abs() < 1e-12
                })
        };
        let mut form = TrajectoryForm::default();
        for t in [
            Trajectory::paper_circle(),
            Trajectory::Hover {
                position_m: Vec3::new(0.01, -0.02, 0.12),
                yaw_rad: 0.5,
            },
            Trajectory::FigureEight {
                center_m: Vec3::new(0.0, 0.0, 0.1),
                amplitude_x_m: 0.1,
                amplitude_y_m: 0.05,
                rate_rad_s: 0.8,
                yaw_rad: 0.0,
            },
        ] {
            form.follow(&t);
            let shown = form.to_trajectory().expect("a valid form");
            assert!(close(&shown, &t), "{shown:?} against {t:?}");
        }
        form.edited = true;
        form.follow(&Trajectory::paper_circle());
        assert_eq!(
            form.kind,
            TrajectoryKind::FigureEight,
            "an edit is never overwritten"
        );
    }

    #[test]
    fn the_trajectory_form_converts_cm_and_degrees_to_si() {
        let form = TrajectoryForm {
            kind: TrajectoryKind::Circle,
            center_cm: [1.0, 2.0, 12.0],
            radius_cm: 8.0,
            yaw_deg: 90.0,
            ..TrajectoryForm::default()
        };
        let Ok(Trajectory::Circle {
            center_m,
            radius_m,
            yaw_rad,
            ..
        }) = form.to_trajectory()
        else {
            panic!("a circle");
        };
        assert!((center_m - Vec3::new(0.01, 0.02, 0.12)).norm() < 1e-15);
        assert!((radius_m - 0.08).abs() < 1e-15);
        assert!((yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        let t = TrajectoryForm::default().to_trajectory().unwrap();
        assert!(
            t.validate(&controller::flight::FlightConfig::paper().trajectory_limits)
                .is_ok()
        );
    }

    #[test]
    fn waypoint_text_is_parsed_or_refused_naming_the_line() {
        let mut form = TrajectoryForm {
            kind: TrajectoryKind::Waypoints,
            ..TrajectoryForm::default()
        };
        let Ok(Trajectory::Waypoints { points }) = form.to_trajectory() else {
            panic!()
        };
        assert_eq!(points.len(), 4);
        assert!((points[2].position_m.z - 0.12).abs() < 1e-15);
        form.waypoints = "0 0 0 10\n5 x 0 10".to_owned();
        assert!(form.to_trajectory().unwrap_err().contains("line 2"));
        form.waypoints = "1 2".to_owned();
        assert!(form.to_trajectory().unwrap_err().contains("line 1"));
    }

    #[test]
    fn only_changed_edits_are_sent_and_bad_text_stays_local() {
        let schema = schema();
        let current: BTreeMap<_, _> = controller::params::ParamSet::defaults()
            .iter()
            .map(|(k, v)| (k.to_owned(), v))
            .collect();
        let mut form = ParamForm::default();
        form.edits.insert(
            "position.kp_xy".to_owned(),
            display(&current["position.kp_xy"]),
        );
        assert!(
            form.batch(&schema, &current).is_none(),
            "an unchanged edit is not pending"
        );
        form.edits
            .insert("position.kp_xy".to_owned(), "0.02".to_owned());
        form.edits
            .insert("position.anti_windup".to_owned(), "maybe".to_owned());
        assert!(form.batch(&schema, &current).is_none(), "nothing half-sent");
        assert!(form.errors["position.anti_windup"].contains("true or false"));
        let flipped = current["position.anti_windup"] != ParamValue::Bool(true);
        form.edits
            .insert("position.anti_windup".to_owned(), flipped.to_string());
        let batch = form.batch(&schema, &current).unwrap();
        assert_eq!(batch["position.kp_xy"], ParamValue::Number(0.02));
        assert_eq!(batch["position.anti_windup"], ParamValue::Bool(flipped));
        form.refused(
            &[ParamError {
                min: Some(1e-5),
                max: Some(1.0),
                ..ParamError::new("position.kp_xy", 0.02, "too stiff")
            }],
            "refused",
        );
        assert_eq!(form.errors["position.kp_xy"], "too stiff [0.00001, 1]");
        form.applied(&["position.kp_xy".to_owned()]);
        assert!(
            !form.edits.contains_key("position.kp_xy")
                && !form.errors.contains_key("position.kp_xy")
        );
    }

    #[test]
    fn choice_values_must_be_one_of_the_names() {
        let schema = schema();
        let entry = schema.iter().find(|e| e.kind == "choice").unwrap();
        assert!(parse_value(entry, &entry.choices[0]).is_ok());
        assert!(parse_value(entry, "nonsense").is_err());
        let real = schema.iter().find(|e| e.kind == "real").unwrap();
        assert!(parse_value(real, "inf").is_err() && parse_value(real, "1e-3").is_ok());
    }
}
