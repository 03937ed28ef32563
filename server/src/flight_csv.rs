//! The per-tick CSV of one flight (`beeline fly`): one row per control tick, the telemetry
//! record's columns (`protocol/RECORD.md`: the SI unit in each name, quaternions scalar first,
//! Euler angles intrinsic Z-Y-X, the simulator's truth in the `true_*` columns).

use std::io::{self, Write};

use protocol::TelemetrySample;
use sim::simulation::SimSample;

/// Writes flight samples as CSV rows.
#[derive(Debug)]
pub struct CsvWriter<W: Write> {
    out: W,
    row: String,
}

impl<W: Write> CsvWriter<W> {
    /// Starts a CSV with its header row.
    ///
    /// # Errors
    /// When writing fails.
    pub fn new(mut out: W) -> io::Result<Self> {
        writeln!(out, "{}", TelemetrySample::csv_header())?;
        Ok(Self {
            out,
            row: String::new(),
        })
    }

    /// Writes one tick: the record the station would publish for it (a headless flight has no
    /// wall clock, so `unix_time_ns` is 0), with the simulator's truth.
    ///
    /// # Errors
    /// When writing fails.
    pub fn write(&mut self, s: &SimSample) -> io::Result<()> {
        self.row.clear();
        TelemetrySample::from_flight(&s.flight, 0, Some(&s.truth)).write_csv_row(&mut self.row);
        self.row.push('\n');
        self.out.write_all(self.row.as_bytes())
    }

    /// Flushes and returns the writer.
    ///
    /// # Errors
    /// When flushing fails.
    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::flight::{FlightConfig, Mode};
    use controller::trajectory::Trajectory;
    use sim::scenario::Scenario;
    use sim::simulation::Simulation;

    #[test]
    fn every_row_has_one_value_per_column_and_the_truth() {
        let mut sim = Simulation::new(
            FlightConfig::paper(),
            Mode::PAPER,
            Trajectory::paper_hover(),
            &Scenario::nominal(),
            1,
        )
        .unwrap();
        let mut w = CsvWriter::new(Vec::new()).unwrap();
        for _ in 0..10 {
            w.write(&sim.step()).unwrap();
        }
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 11);
        let header: Vec<&str> = lines[0].split(',').collect();
        assert!(lines.iter().all(|l| l.split(',').count() == header.len()));
        let truth = header.iter().position(|c| *c == "true_attitude_wxyz_w");
        let last: Vec<&str> = lines[10].split(',').collect();
        assert_eq!(last[truth.unwrap()], "1", "level at rest, and known");
        assert_eq!(last[0], "9", "tick");
        assert!(
            (last[1].parse::<f64>().unwrap() - 0.0045).abs() < 1e-15,
            "time of tick 9"
        );
    }
}
