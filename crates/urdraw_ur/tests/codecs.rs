use rand::{Rng, SeedableRng, rngs::SmallRng};
use urdraw_ur::rtde::{self, DataType, Direction, Package};

#[test]
fn every_package_round_trips_and_decoders_survive_random_bytes() {
    let packages = [
        Package::RequestProtocolVersion(2),
        Package::GetUrControlVersion,
        Package::SetupOutputs {
            frequency: 125.0,
            names: vec!["timestamp".into(), "actual_q".into()],
        },
        Package::SetupInputs(vec!["input_int_register_18".into()]),
        Package::Start,
        Package::Pause,
        Package::Data {
            recipe: 3,
            payload: vec![1, 2, 3, 4],
        },
        Package::Text {
            message: "hello".into(),
            source: "urdraw".into(),
            level: 3,
        },
    ];
    for p in &packages {
        assert_eq!(&rtde::decode(&p.encode(), true).unwrap(), p);
    }
    let replies = [
        Package::ProtocolVersionReply(true),
        Package::UrControlVersion([5, 11, 1, 108_318]),
        Package::OutputsReply {
            recipe: 1,
            types: vec!["DOUBLE".into(), "VECTOR6D".into()],
        },
        Package::InputsReply {
            recipe: 2,
            types: vec!["INT32".into()],
        },
        Package::StartReply(true),
        Package::PauseReply(false),
    ];
    for p in &replies {
        assert_eq!(&rtde::decode(&p.encode(), false).unwrap(), p);
    }
    // The exact bytes of UR_PROTOCOLS.md §2.6.
    assert_eq!(
        Package::ProtocolVersionReply(true).encode(),
        [0x00, 0x04, 0x56, 0x01]
    );
    assert_eq!(
        &Package::UrControlVersion([5, 11, 1, 108_318]).encode()[..3],
        [0x00, 0x13, 0x76]
    );
    // Random and mutated bytes: errors, never a panic.
    let mut rng = SmallRng::seed_from_u64(66);
    let mut decoded = 0;
    for i in 0..200_000 {
        let mut bytes: Vec<u8> = if i % 2 == 0 {
            (0..rng.random_range(0..64)).map(|_| rng.random()).collect()
        } else {
            let mut b = packages[i % packages.len()].encode();
            let k = rng.random_range(0..b.len());
            b[k] = rng.random();
            if rng.random_bool(0.3) {
                b.truncate(rng.random_range(0..b.len()));
            }
            b
        };
        if rng.random_bool(0.1) {
            bytes.extend([0u8; 3]);
        }
        for side in [true, false] {
            decoded += usize::from(rtde::decode(&bytes, side).is_ok());
        }
        let types = [DataType::Double, DataType::Vector6d, DataType::Int32];
        let _ = rtde::decode_fields(&types, &bytes);
    }
    assert!(
        decoded > 1000,
        "the mutations should leave some packages valid"
    );
}

#[test]
fn variable_types_are_urs() {
    for (name, t) in [
        ("timestamp", DataType::Double),
        ("actual_q", DataType::Vector6d),
        ("robot_mode", DataType::Int32),
        ("joint_mode", DataType::Vector6Int32),
        ("runtime_state", DataType::Uint32),
        ("actual_digital_input_bits", DataType::Uint64),
        ("actual_tool_accelerometer", DataType::Vector3d),
        ("output_int_register_47", DataType::Int32),
        ("input_double_register_18", DataType::Double),
        ("output_bit_register_64", DataType::Bool),
    ] {
        assert_eq!(
            rtde::variable_type(name, Direction::Output),
            Some(t),
            "{name}"
        );
    }
    assert_eq!(
        rtde::variable_type("output_int_register_48", Direction::Output),
        None
    );
    assert_eq!(rtde::variable_type("actual_q", Direction::Input), None);
    assert_eq!(
        rtde::variable_type("standard_digital_output_mask", Direction::Input),
        Some(DataType::Uint8)
    );
}

#[test]
fn script_parser_reports_line_and_column() {
    use urdraw_ur::script::parse;
    assert!(
        parse("def ok():\n  x = 1 + 2 * 3\n  while x > 0:\n    x = x - 1\n  end\nend\n").is_ok()
    );
    let e = parse("def f():\n  x = (1 + \nend\n").unwrap_err();
    assert_eq!(e.line, 2);
    let e = parse("def f():\n  if x:\n    sleep(1)\nend\n").unwrap_err();
    assert!(e.message.contains("no `end`"), "{e}");
    let e = parse("def f():\n  system(\"rm -rf /\")\nend\n").unwrap_err();
    assert_eq!((e.line, e.column), (2, 3));
    assert!(e.message.contains("unknown function `system`"));
    assert!(parse("def f():\n  sleep(1)\n").is_err(), "no closing end");
    // Random bytes never panic the parser.
    let mut rng = SmallRng::seed_from_u64(5);
    for _ in 0..20_000 {
        let text: String = (0..rng.random_range(0..80))
            .map(|_| {
                *b"def end():=+-*/[]p,0123456789 \nwhileif\"'#abc"
                    .get(rng.random_range(0..47))
                    .unwrap_or(&b' ') as char
            })
            .collect();
        let _ = parse(&text);
        let bytes: Vec<u8> = (0..rng.random_range(0..64)).map(|_| rng.random()).collect();
        let _ = urdraw_ur::primary::decode(&bytes);
        let _ = urdraw_ur::primary::decode_realtime_q(&bytes);
    }
}
