use super::*;
use controller::flight::CONTROL_PERIOD_S;

#[test]
fn the_shipped_configuration_parses_and_resolves() {
    let r = ServerConfig::builtin()
        .resolve(&Overrides::default())
        .unwrap();
    assert_eq!(r.addr.to_string(), "127.0.0.1:8080");
    assert!(r.token_generated && r.token.len() == 32);
    assert!(r.pacing.paced);
    assert_eq!(r.mode, Mode::PAPER);
    assert!(
        (r.params
            .value(controller::params::key::failsafe::mocap_stale_s)
            - 0.05)
            .abs()
            < 1e-15
    );
}

#[test]
fn unknown_keys_are_rejected_by_name() {
    let e = ServerConfig::parse("x.toml", "[loop]\nspeeed = 2.0\n").unwrap_err();
    assert!(e.to_string().contains("speeed"), "{e}");
    let e = ServerConfig::parse("x.toml", "[serverr]\n").unwrap_err();
    assert!(e.to_string().contains("serverr"), "{e}");
}

#[test]
fn overrides_beat_the_file_and_bad_values_name_their_key() {
    let c = ServerConfig::parse(
        "x.toml",
        "[server]\naddr = \"127.0.0.1:1\"\ntoken = \"from-file-token\"\n",
    )
    .unwrap();
    let r = c
        .resolve(&Overrides {
            addr: Some("0.0.0.0:9000".to_owned()),
            token: None,
        })
        .unwrap();
    assert_eq!(r.addr.to_string(), "0.0.0.0:9000");
    assert_eq!(
        (r.token.as_str(), r.token_generated),
        ("from-file-token", false)
    );
    let e = c
        .resolve(&Overrides {
            addr: Some("nowhere".to_owned()),
            token: None,
        })
        .unwrap_err();
    assert!(e.to_string().starts_with("server.addr = nowhere"), "{e}");
    let e = ServerConfig::parse("x.toml", "[loop]\nspeed = 0.0\n")
        .unwrap()
        .resolve(&Overrides::default())
        .unwrap_err();
    assert!(e.to_string().contains("loop.speed"), "{e}");
}

#[test]
fn a_token_file_gives_its_first_line_and_a_bad_one_is_refused_by_name() {
    let dir = std::env::temp_dir().join(format!("beeline-token-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("token");
    std::fs::write(&good, "  s3cret-operator-token \nignored\n").unwrap();
    assert_eq!(
        token_from_file(good.to_str().unwrap()).unwrap(),
        "s3cret-operator-token"
    );
    let empty = dir.join("empty");
    std::fs::write(&empty, "\n").unwrap();
    let e = token_from_file(empty.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("BEELINE_TOKEN_FILE") && e.contains("no token"),
        "{e}"
    );
    let e = token_from_file(dir.join("absent").to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("BEELINE_TOKEN_FILE") && e.contains("cannot be read"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_connection_limit_out_of_its_range_is_refused_by_name() {
    for (key, value) in [
        ("max_ws_clients", "0"),
        ("max_ws_messages_per_s", "0"),
        ("max_failed_auth", "100000"),
    ] {
        let text = format!("[server]\n{key} = {value}\n");
        let e = ServerConfig::parse("x.toml", &text)
            .unwrap()
            .resolve(&Overrides::default())
            .unwrap_err();
        assert!(e.to_string().starts_with(&format!("server.{key}")), "{e}");
    }
    let e = ServerConfig::parse("x.toml", "[server]\nmax_ws_clients = -1\n").unwrap_err();
    assert!(e.to_string().contains("max_ws_clients"), "{e}");
}

#[test]
fn a_spin_window_not_shorter_than_the_tick_is_refused_by_name_without_a_panic() {
    for spin in ["1e30", "500", "-1", "nan", "inf"] {
        let text = format!("[loop]\nspin_window_us = {spin}\n");
        let e = ServerConfig::parse("x.toml", &text)
            .unwrap()
            .resolve(&Overrides::default())
            .unwrap_err();
        assert!(e.to_string().starts_with("loop.spin_window_us"), "{e}");
    }
    // At 4× real time the wall tick is 125 µs: 150 µs no longer fits.
    let e = ServerConfig::parse("x.toml", "[loop]\nspeed = 4.0\nspin_window_us = 150\n")
        .unwrap()
        .resolve(&Overrides::default())
        .unwrap_err();
    assert!(e.to_string().contains("125"), "{e}");
    assert!(
        ServerConfig::parse("x.toml", "[loop]\nspin_window_us = 499\n")
            .unwrap()
            .resolve(&Overrides::default())
            .is_ok()
    );
}

#[test]
fn the_shipped_arena_configuration_resolves_and_a_bad_key_is_named() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/arena.toml"),
    )
    .unwrap();
    let r = resolved(&text);
    let arena = r.arena.expect("an arena vehicle");
    assert_eq!(arena.mocap.to_string(), "Bee@127.0.0.1:3883");
    assert_eq!(arena.drive.port(), 9000);
    assert_eq!(arena.mocap_sensor, 0);
    assert!(
        r.trim.is_none(),
        "a real vehicle is not trimmed in simulation"
    );
    assert!(resolved("").arena.is_none(), "the simulation by default");
    for (bad, key) in [
        ("mocap = \"127.0.0.1:3883\"", "arena.mocap"),
        ("drive = \"127.0.0.1:9000\"", "arena.drive"),
        ("axes = [\"x\", \"z\", \"y\"]", "arena.axes"),
        ("axes = [\"x\", \"w\", \"z\"]", "arena.axes"),
        ("gate_max_speed_m_s = -1.0", "arena.gate_max_speed_m_s"),
        ("gate_max_rate_rad_s = 0.0", "arena.gate_max_rate_rad_s"),
        ("metres_per_unit = -0.001", "arena.metres_per_unit"),
        ("mocap_sensor = 2147483648", "arena.mocap_sensor"),
    ] {
        let e = ServerConfig::parse(
            "x.toml",
            &format!("[vehicle]\nkind = \"arena\"\n[arena]\n{bad}\n"),
        )
        .unwrap()
        .resolve(&Overrides::default())
        .unwrap_err();
        assert!(e.to_string().starts_with(key), "{bad}: {e}");
    }
    assert!(ServerConfig::parse("x.toml", "[arena]\nmocapp = \"x\"\n").is_err());
    assert!(ServerConfig::parse("x.toml", "[arena]\nmocap_sensor = -1\n").is_err());
}

#[test]
fn the_configuration_in_force_has_every_section_with_its_defaults_and_never_the_token() {
    let r = ServerConfig::parse(
        "x.toml",
        "[server]\ntoken = \"secret-token-123\"\n[vehicle]\nseed = 9\n[params]\n\"position.kp_xy\" = 0.02\n",
    )
    .unwrap()
    .resolve(&Overrides {
        addr: Some("127.0.0.1:9001".to_owned()),
        token: None,
    })
    .unwrap();
    let c = &r.configuration;
    for section in ["server", "loop", "vehicle", "arena", "recording", "params"] {
        assert!(c.get(section).is_some(), "{section} missing: {c}");
    }
    assert_eq!(c["server"]["addr"], "127.0.0.1:9001", "the override");
    assert_eq!(c["vehicle"]["seed"], 9);
    assert_eq!(c["loop"]["telemetry_ring"], 8192, "a default");
    assert_eq!(c["recording"]["queue"], 4096, "a default");
    assert_eq!(c["params"]["position.kp_xy"], 0.02);
    assert!(c["server"]["token"].is_null(), "{c}");
    assert!(!c.to_string().contains("secret-token-123"));
}

fn resolved(text: &str) -> Resolved {
    ServerConfig::parse("x.toml", text)
        .unwrap()
        .resolve(&Overrides::default())
        .unwrap()
}

#[test]
// The mixer's gains are copied from the trim, not recomputed: equality is exact.
#[allow(clippy::float_cmp)]
fn the_simulated_vehicle_is_trimmed_unless_told_not_to_and_patches_keep_the_trim() {
    let nominal = controller::vehicle::VehicleParams::bee_plus_plus().lift_gain_n_per_v2;
    let r = resolved("[vehicle]\nscenario = \"paper\"\nseed = 1003\n");
    let trim = r.trim.expect("trimmed by default");
    assert_eq!(
        r.flight_config.mixer.lift_gain_n_per_v2,
        trim.lift_gain_n_per_v2
    );
    // Seed 1003's back-left wing is weak: its calibrated gain is well below nominal.
    assert!(trim.lift_gain_n_per_v2[1] < 0.9 * nominal[1], "{trim:?}");
    // A parameter set certified later (a PATCH) flies with the same trim.
    let info = crate::hub::StationInfo {
        vehicle: "sim".to_owned(),
        scenario: "paper".to_owned(),
        nominal_vehicle: controller::vehicle::VehicleParams::bee_plus_plus(),
        trim: r.trim,
        links: None,
        recorder: None,
        replay: None,
    };
    let (patched, _) = r
        .params
        .with_changes(
            &[("position.kp_xy".to_owned(), ParamValue::Number(0.02))],
            false,
        )
        .unwrap();
    let config = info.flight_config(&patched, CONTROL_PERIOD_S).unwrap();
    assert_eq!(config.mixer.lift_gain_n_per_v2, trim.lift_gain_n_per_v2);

    let r = resolved("[vehicle]\nscenario = \"paper\"\nseed = 1003\ntrim = \"none\"\n");
    assert!(r.trim.is_none());
    assert_eq!(r.flight_config.mixer.lift_gain_n_per_v2, nominal);
    let e = ServerConfig::parse("x.toml", "[vehicle]\ntrim = \"sometimes\"\n").unwrap_err();
    assert!(e.to_string().contains("sometimes"), "{e}");
}

#[test]
fn bad_parameter_overrides_are_reported_with_their_keys() {
    let c = ServerConfig::parse(
        "x.toml",
        "[params]\n\"failsafe.mocap_stale_s\" = -1.0\n\"no.such\" = 1.0\n",
    )
    .unwrap();
    let e = c.resolve(&Overrides::default()).unwrap_err().to_string();
    assert!(
        e.contains("failsafe.mocap_stale_s") && e.contains("no.such"),
        "{e}"
    );
}
