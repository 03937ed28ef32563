use super::*;
use controller::flight::{PositionController, RateEstimator};

fn zeroed() -> TelemetrySample {
    TelemetrySample::resting(0, 0.0, FlightState::Disarmed)
}

fn sample(tick: u64) -> TelemetrySample {
    let mut s = TelemetrySample::resting(tick, tick as f64 * 5e-4, FlightState::Failsafe);
    s.unix_time_ns = 1_800_000_000_000_000_000 + tick;
    s.failsafe = Some(FailsafeReason::NonFinite);
    s.pre_arm = 0b10_0101;
    s.mode.controller = PositionController::Benchmark;
    s.mode.estimator = RateEstimator::Lpf;
    s.flags = flags::NEW_FRAME | flags::SATURATED_MIXER | flags::EKF_REINITIALISED;
    s.ekf_gate_rejections = 17;
    s.ekf_reinitialisations = 2;
    s.position_m = [0.01, -0.02, 0.1];
    s.voltages_v = [180.0, 181.0, 182.0, 183.0];
    s.true_position_m = Some([1.0, 2.0, 3.0]);
    s.true_attitude_wxyz = None;
    s.mocap_age_s = Some(0.002);
    s.thrust_n = 9.3e-4;
    s
}

#[test]
fn a_record_is_exactly_the_sum_of_its_fields() {
    let mut out = vec![0xAA];
    sample(1).write_record(&mut out);
    assert_eq!(out.len(), 1 + RECORD_BYTES, "appended, not overwritten");
    assert_eq!(out[0], 0xAA);
    let sum: usize = TelemetrySample::FIELDS.iter().map(|f| f.bytes).sum();
    assert_eq!(sum, RECORD_BYTES);
    assert_eq!(
        RECORD_BYTES, 360,
        "layout version 3 is 360 bytes since `pre_arm` was appended (358 before)"
    );
}

#[test]
fn frames_round_trip_every_field() {
    let samples = [sample(7), zeroed(), sample(9)];
    let mut out = Vec::new();
    encode_frame(&samples, 42, &mut out).expect("a short frame");
    assert_eq!(out.len(), FRAME_HEADER_BYTES + 3 * RECORD_BYTES);
    let frame = decode_frame(&out).unwrap();
    assert_eq!(frame.skipped, 42);
    assert_eq!(frame.samples, samples);
}

#[test]
fn a_longer_record_from_a_later_version_is_read_by_its_known_prefix() {
    let mut out = Vec::new();
    encode_frame(&[sample(3), sample(4)], 0, &mut out).expect("a short frame");
    let size = RECORD_BYTES + 6;
    let mut longer = out[..FRAME_HEADER_BYTES].to_vec();
    longer[6..8].copy_from_slice(&u16::try_from(size).unwrap().to_le_bytes());
    for r in out[FRAME_HEADER_BYTES..].chunks(RECORD_BYTES) {
        longer.extend_from_slice(r);
        longer.extend_from_slice(&[9; 6]);
    }
    let frame = decode_frame(&longer).unwrap();
    assert_eq!(frame.samples, [sample(3), sample(4)]);
}

#[test]
fn more_samples_than_one_frame_holds_are_split_into_frames_not_a_panic() {
    let n = MAX_FRAME_SAMPLES + 10;
    let samples: Vec<TelemetrySample> = (0..n as u64).map(sample).collect();
    let mut out = Vec::new();
    assert_eq!(encode_frame(&samples, 0, &mut out), Err(FrameTooLong(n)));
    let frames = encode_frames(&samples, 5, MAX_FRAME_SAMPLES);
    assert_eq!(frames.len(), 2);
    let decoded: Vec<TelemetryFrame> = frames.iter().map(|f| decode_frame(f).unwrap()).collect();
    assert_eq!((decoded[0].skipped, decoded[1].skipped), (5, 0));
    assert_eq!(decoded[1].samples.len(), 10);
    let all: Vec<TelemetrySample> = decoded.into_iter().flat_map(|f| f.samples).collect();
    assert_eq!(all, samples);
}

#[test]
fn documented_offsets_hold_the_documented_fields() {
    use TelemetryField as F;
    let mut out = Vec::new();
    sample(3).write_record(&mut out);
    let u64_at = |o: usize| u64::from_le_bytes(out[o..o + 8].try_into().unwrap());
    let f32_at = |o: usize| f32::from_le_bytes(out[o..o + 4].try_into().unwrap());
    assert_eq!(u64_at(0), 3);
    assert_eq!(out[24], 6, "failsafe state code");
    assert_eq!(out[25], 4, "non_finite reason code");
    assert_eq!((out[26], out[27]), (1, 1), "benchmark, lpf");
    assert_eq!(
        u16::from_le_bytes([out[28], out[29]]),
        flags::NEW_FRAME | flags::SATURATED_MIXER | flags::EKF_REINITIALISED
    );
    assert_eq!(u64_at(30), 17, "gate rejections");
    assert_eq!(u64_at(54), 2, "re-initialisations");
    assert_eq!(TelemetrySample::offset(F::position_m), 62);
    assert!((f32_at(62 + 8) - 0.1).abs() < 1e-7, "position z");
    let thrust = TelemetrySample::offset(F::thrust_n);
    // 48 f32s after the position, the measured attitude's four among them.
    assert_eq!(thrust, 62 + 4 * 52);
    assert!((f32_at(thrust) - 9.3e-4).abs() < 1e-10);
    assert!(
        (f32_at(thrust + 16) - 180.0).abs() < 1e-6,
        "voltage 1 after 3 torques"
    );
    let truth = TelemetrySample::offset(F::true_position_m);
    assert!((f32_at(truth) - 1.0).abs() < 1e-7 && (f32_at(truth + 8) - 3.0).abs() < 1e-7);
    let attitude = TelemetrySample::offset(F::true_attitude_wxyz);
    assert!(f32_at(attitude).is_nan(), "absent truth is NaN");
}

#[test]
fn every_float_field_is_written_at_its_offset() {
    let base = serde_json::to_value(zeroed()).unwrap();
    for (i, field) in TelemetrySample::FIELDS.iter().enumerate() {
        if !field.plotted {
            continue;
        }
        let mut json = base.clone();
        let marker = 100.0 + i as f32;
        json[field.name] = if field.width == 1 {
            serde_json::json!(marker)
        } else {
            serde_json::json!(vec![marker; field.width])
        };
        let s: TelemetrySample = serde_json::from_value(json).unwrap();
        let mut out = Vec::new();
        s.write_record(&mut out);
        let at: usize = TelemetrySample::FIELDS[..i].iter().map(|f| f.bytes).sum();
        for k in 0..field.width {
            let o = at + 4 * k;
            let v = f32::from_le_bytes(out[o..o + 4].try_into().unwrap());
            assert!((v - marker).abs() < 1e-4, "{} component {k}", field.name);
        }
    }
}

#[test]
fn malformed_frames_are_refused_with_the_reason() {
    let mut out = Vec::new();
    encode_frame(&[sample(1)], 0, &mut out).expect("a short frame");
    assert!(matches!(
        decode_frame(&out[..100]),
        Err(TelemetryDecodeError::Truncated { .. })
    ));
    let mut bad = out.clone();
    bad[0] = b'X';
    assert_eq!(decode_frame(&bad), Err(TelemetryDecodeError::BadMagic));
    let mut old = out.clone();
    old[3] = b'1';
    assert_eq!(
        decode_frame(&old),
        Err(TelemetryDecodeError::OtherVersion { found: '1' })
    );
    let mut bad = out.clone();
    bad[FRAME_HEADER_BYTES + 24] = 99;
    assert!(matches!(
        decode_frame(&bad),
        Err(TelemetryDecodeError::BadCode { offset: 24, .. })
    ));
    let mut bad = out.clone();
    bad[FRAME_HEADER_BYTES + 27] = 2;
    assert_eq!(
        decode_frame(&bad),
        Err(TelemetryDecodeError::BadCode {
            record: 0,
            offset: 27,
            value: 2,
            what: "estimator"
        })
    );
    let mut bad = out.clone();
    // Failsafe reasons are 1–6 (0: none).
    bad[FRAME_HEADER_BYTES + 25] = 7;
    assert!(matches!(
        decode_frame(&bad),
        Err(TelemetryDecodeError::BadCode {
            offset: 25,
            value: 7,
            ..
        })
    ));
    assert!(decode_frame(&[]).is_err());
}

#[test]
fn non_finite_values_are_null_in_json_and_read_back_as_nan() {
    let mut s = sample(5);
    s.position_m = [f32::NAN, 0.1, f32::INFINITY];
    s.thrust_n = f32::NAN;
    s.true_position_m = Some([f32::NAN; 3]);
    let json = serde_json::to_value(s).unwrap();
    assert_eq!(json["position_m"], serde_json::json!([null, 0.1_f32, null]));
    assert!(json["thrust_n"].is_null());
    let back: TelemetrySample = serde_json::from_value(json).unwrap();
    assert!(back.position_m[0].is_nan() && back.position_m[2].is_nan());
    assert!((back.position_m[1] - 0.1).abs() < 1e-7);
    assert!(back.thrust_n.is_nan());
    assert!(
        back.true_position_m
            .is_some_and(|p| p.iter().all(|x| x.is_nan()))
    );
    let mut bad = serde_json::to_value(sample(5)).unwrap();
    bad["position_m"] = serde_json::json!([1.0, 2.0]);
    let e = serde_json::from_value::<TelemetrySample>(bad).unwrap_err();
    assert!(e.to_string().contains("3 numbers"), "{e}");
}

#[test]
fn json_form_round_trips() {
    let s = sample(5);
    let json = serde_json::to_string(&s).unwrap();
    let back: TelemetrySample = serde_json::from_str(&json).unwrap();
    assert_eq!(back, s);
}

/// The keys of a JSON object, in the order they are written.
fn keys_in_order(json: &str) -> Vec<String> {
    struct Keys(Vec<String>);
    impl<'de> serde::de::Visitor<'de> for &mut Keys {
        type Value = ();
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an object")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
            while let Some(k) = map.next_key::<String>()? {
                map.next_value::<serde::de::IgnoredAny>()?;
                self.0.push(k);
            }
            Ok(())
        }
    }
    let mut keys = Keys(Vec::new());
    let mut de = serde_json::Deserializer::from_str(json);
    serde::Deserializer::deserialize_map(&mut de, &mut keys).unwrap();
    keys.0
}

#[test]
fn json_keys_csv_columns_and_wire_fields_are_the_declared_fields_in_order() {
    let names: Vec<&str> = TelemetrySample::FIELDS.iter().map(|f| f.name).collect();
    let json = serde_json::to_string(&sample(2)).unwrap();
    assert_eq!(keys_in_order(&json), names);
    let header = TelemetrySample::csv_header();
    let columns: Vec<&str> = header.split(',').collect();
    let mut expected = Vec::new();
    for f in TelemetrySample::FIELDS {
        if f.parts.is_empty() {
            expected.push(f.name.to_owned());
        } else {
            expected.extend(f.parts.iter().map(|p| format!("{}_{p}", f.name)));
        }
        if let Some(suffix) = f.unit.name_suffix() {
            assert!(
                f.name.ends_with(suffix),
                "{} is not named in {suffix}",
                f.name
            );
        }
    }
    assert_eq!(columns, expected);
    assert_eq!(columns[..4], ["tick", "time_s", "unix_time_ns", "state"]);
    assert!(columns.contains(&"position_m_z") && columns.contains(&"voltages_v_4"));
    let mut row = String::new();
    sample(2).write_csv_row(&mut row);
    let cells: Vec<&str> = row.split(',').collect();
    assert_eq!(cells.len(), columns.len());
    let cell = |c: &str| cells[columns.iter().position(|x| *x == c).unwrap()];
    assert_eq!(cell("state"), "failsafe");
    assert_eq!(cell("failsafe"), "non_finite");
    assert_eq!(
        (cell("mode_controller"), cell("mode_estimator")),
        ("benchmark", "lpf")
    );
    assert_eq!(cell("position_m_z"), "0.1");
    assert_eq!(
        cell("true_attitude_wxyz_w"),
        "",
        "absent truth is an empty cell"
    );
    let plotted: usize = TelemetrySample::FIELDS
        .iter()
        .filter(|f| f.plotted)
        .map(|f| f.width)
        .sum();
    assert_eq!(plotted, TelemetrySample::PLOT_CHANNELS);
    let values = sample(2).plot_values();
    let z = TelemetrySample::plot_channel(TelemetryField::position_m, 2);
    assert!((values[z] - 0.1).abs() < 1e-7);
}

#[test]
fn the_layout_document_is_generated_from_the_declaration() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/RECORD.md");
    let now = layout_markdown();
    if std::env::var_os("BEELINE_BLESS").is_some() {
        std::fs::write(path, &now).unwrap();
    }
    let doc = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        doc == now,
        "protocol/RECORD.md is stale; regenerate it with BEELINE_BLESS=1 cargo test -p protocol"
    );
}
