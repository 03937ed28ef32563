//! Golden file of a short seeded flight (STYLE: PX4-style change indicator). Any numeric change
//! to the plant, the estimators or the control laws shows up as a diff of
//! `tests/golden/paper_hover_seed7.csv` in review. To accept an intended change, run
//! `BEELINE_BLESS=1 cargo test -p controller --test golden` and commit the new file.

use std::fmt::Write as _;
use std::path::PathBuf;

use controller::flight::{FlightConfig, Mode};
use controller::math::quat::euler_zyx;
use controller::trajectory::Trajectory;
use sim::scenario::Scenario;
use sim::simulation::{FlightPlan, fly};

const HEADER: &str = "t_s,state,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad,est_roll_rad,est_pitch_rad,est_yaw_rad,fad_x_n,fad_y_n,fad_z_n,thrust_n,tau_x_nm,tau_y_nm,tau_z_nm,v1_v,v2_v,v3_v,v4_v";
/// Every 100th tick (20 Hz) of a 3-s paper-scenario hover, take-off included.
const DECIMATION: u64 = 100;

fn golden_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/paper_hover_seed7.csv")
}

fn render() -> String {
    let mut plan = FlightPlan::paper(Trajectory::paper_hover(), 3.0);
    plan.land = false;
    let mut out = String::from(HEADER);
    out.push('\n');
    fly(
        FlightConfig::paper(),
        Mode::PAPER,
        &plan,
        &Scenario::paper(),
        7,
        |s| {
            if s.flight.tick % DECIMATION != 0 {
                return;
            }
            let f = &s.flight;
            let e = euler_zyx(&s.truth.attitude);
            let ee = euler_zyx(&f.attitude);
            let mut row = vec![f.time_s];
            row.extend(s.truth.position_m.iter());
            row.extend(e.iter());
            row.extend(ee.iter());
            row.extend(f.adaptive_force_n.iter());
            row.push(f.thrust_n);
            row.extend(f.torque_nm.iter());
            row.extend(f.voltages_v.iter());
            let _ = write!(out, "{:.6}", row[0]);
            let _ = write!(out, ",{}", f.state.name());
            for v in &row[1..] {
                let _ = write!(out, ",{v:.9e}");
            }
            out.push('\n');
        },
    )
    .expect("the golden flight flies");
    out
}

fn close(a: &str, b: &str) -> bool {
    match (a.parse::<f64>(), b.parse::<f64>()) {
        (Ok(x), Ok(y)) => (x - y).abs() <= 1e-12 + 1e-6 * x.abs().max(y.abs()),
        _ => a == b,
    }
}

#[test]
fn seeded_paper_hover_matches_the_golden_file() {
    let now = render();
    let path = golden_path();
    if std::env::var_os("BEELINE_BLESS").is_some() {
        std::fs::write(&path, &now).expect("write the golden file");
        return;
    }
    let golden = std::fs::read_to_string(&path).expect("golden file present (bless to create)");
    let (g_lines, n_lines): (Vec<&str>, Vec<&str>) =
        (golden.lines().collect(), now.lines().collect());
    assert_eq!(g_lines.len(), n_lines.len(), "row count changed");
    for (row, (g, n)) in g_lines.iter().zip(&n_lines).enumerate() {
        let ok = g.split(',').count() == n.split(',').count()
            && g.split(',').zip(n.split(',')).all(|(a, b)| close(a, b));
        assert!(
            ok,
            "row {row} changed:\n golden: {g}\n    now: {n}\n(bless with BEELINE_BLESS=1 if intended)"
        );
    }
}
