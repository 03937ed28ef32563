//! The record layout's documentation, generated from the record's declaration.

use controller::flight::{FailsafeReason, FlightState, PreArmCheck};

use crate::record::Code;

use super::{FRAME_MAGIC, RECORD_BYTES, TelemetrySample, flags};

fn names<T: Code>() -> Vec<&'static str> {
    T::TABLE.iter().map(|(_, n)| *n).collect()
}

/// The record layout's documentation (`protocol/RECORD.md`), generated from the declaration:
/// the field table, the code tables and the flag bits.
#[must_use]
pub fn layout_markdown() -> String {
    use std::fmt::Write as _;
    let mut out = format!(
        "### Record, layout version {} ({RECORD_BYTES} bytes)\n\n{}",
        char::from(FRAME_MAGIC[3]),
        crate::record::layout_table(TelemetrySample::FIELDS)
    );
    let mut codes = |title: &str, names: Vec<&str>, first: usize| {
        let _ = write!(out, "\n**{title}:**");
        for (i, name) in names.iter().enumerate() {
            let _ = write!(out, " {} `{name}`", i + first);
        }
        out.push('\n');
    };
    codes("`state`", names::<FlightState>(), 0);
    codes("`failsafe`", names::<FailsafeReason>(), 1);
    codes(
        "`mode` controller",
        names::<controller::flight::PositionController>(),
        0,
    );
    codes(
        "`mode` estimator",
        names::<controller::flight::RateEstimator>(),
        0,
    );
    out.push_str("\n**`flags` bits:**\n\n| bit | name | meaning |\n|---:|---|---|\n");
    for (bit, name, doc) in flags::ALL {
        let _ = writeln!(
            out,
            "| {} | `{name}` | {} |",
            bit.trailing_zeros(),
            doc.trim()
        );
    }
    out.push_str("\n**`pre_arm` bits** (set: the check fails):\n\n| bit | name | fails when |\n|---:|---|---|\n");
    for c in PreArmCheck::ALL {
        let _ = writeln!(
            out,
            "| {} | `{}` | {} |",
            c.bit().trailing_zeros(),
            c.name(),
            c.failure()
        );
    }
    out
}
