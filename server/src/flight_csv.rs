//! The per-tick CSV of one flight (`beeline fly`): one row per control tick, SI units in the
//! column names, quaternions scalar first (`q_NB`), Euler angles intrinsic Z-Y-X.

use std::io::{self, Write};

use controller::math::quat::euler_zyx;
use controller::math::{Quat, Vec3};
use sim::simulation::SimSample;

/// Column names, in order.
pub const COLUMNS: &[&str] = &[
    "t_s",
    "tick",
    "state",
    "ref_x_m",
    "ref_y_m",
    "ref_z_m",
    "x_m",
    "y_m",
    "z_m",
    "meas_x_m",
    "meas_y_m",
    "meas_z_m",
    "vx_m_s",
    "vy_m_s",
    "vz_m_s",
    "qw",
    "qx",
    "qy",
    "qz",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "est_qw",
    "est_qx",
    "est_qy",
    "est_qz",
    "des_qw",
    "des_qx",
    "des_qy",
    "des_qz",
    "des_roll_rad",
    "des_pitch_rad",
    "des_yaw_rad",
    "w_x_rad_s",
    "w_y_rad_s",
    "w_z_rad_s",
    "w_est_x_rad_s",
    "w_est_y_rad_s",
    "w_est_z_rad_s",
    "w_des_x_rad_s",
    "w_des_y_rad_s",
    "w_des_z_rad_s",
    "f_d_x_n",
    "f_d_y_n",
    "f_d_z_n",
    "f_ad_x_n",
    "f_ad_y_n",
    "f_ad_z_n",
    "thrust_n",
    "tau_x_nm",
    "tau_y_nm",
    "tau_z_nm",
    "v1_v",
    "v2_v",
    "v3_v",
    "v4_v",
];

/// Writes flight samples as CSV rows.
#[derive(Debug)]
pub struct CsvWriter<W: Write> {
    out: W,
}

fn put3(out: &mut impl Write, v: &Vec3) -> io::Result<()> {
    write!(out, ",{},{},{}", v.x, v.y, v.z)
}

fn put_q(out: &mut impl Write, q: &Quat) -> io::Result<()> {
    write!(out, ",{},{},{},{}", q.w, q.i, q.j, q.k)
}

impl<W: Write> CsvWriter<W> {
    /// Starts a CSV with its header row.
    ///
    /// # Errors
    /// When writing fails.
    pub fn new(mut out: W) -> io::Result<Self> {
        writeln!(out, "{}", COLUMNS.join(","))?;
        Ok(Self { out })
    }

    /// Writes one tick. Positions and attitudes are the simulator's truth; `meas_*` is what the
    /// mocap delivered; `est_*` and `w_est_*` are the estimates the attitude law used.
    ///
    /// # Errors
    /// When writing fails.
    pub fn write(&mut self, s: &SimSample) -> io::Result<()> {
        let f = &s.flight;
        let o = &mut self.out;
        write!(o, "{},{},{}", f.time_s, f.tick, f.state.name())?;
        put3(o, &f.setpoint.position_m)?;
        put3(o, &s.truth.position_m)?;
        put3(o, &f.position_m)?;
        put3(o, &s.truth.velocity_m_s)?;
        put_q(o, &s.truth.attitude)?;
        put3(o, &euler_zyx(&s.truth.attitude))?;
        put_q(o, &f.attitude)?;
        put_q(o, &f.desired_attitude)?;
        put3(o, &euler_zyx(&f.desired_attitude))?;
        put3(o, &s.truth.body_rate_rad_s)?;
        put3(o, &f.rate_rad_s)?;
        put3(o, &f.desired_rate_rad_s)?;
        put3(o, &f.desired_force_n)?;
        put3(o, &f.adaptive_force_n)?;
        write!(o, ",{}", f.thrust_n)?;
        put3(o, &f.torque_nm)?;
        for v in f.voltages_v {
            write!(o, ",{v}")?;
        }
        writeln!(o)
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
    fn every_row_has_one_value_per_column() {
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
        assert!(lines.iter().all(|l| l.split(',').count() == COLUMNS.len()));
    }
}
