//! Every spec error is found when the spec is loaded, before anything boots, and names
//! `file:line:column` and the rule it breaks.
use std::path::Path;

use rig_scenario::{Scenario, SpecError};

const HEAD: &str = r#"name = "spec-errors"
duration_ms = 100

[[node]]
kind = "emulated-ia"
name = "ia"
poll = [1]

[[node]]
kind = "qemu"
name = "mf1"
firmware = "mf"
address = 1

[[servo]]
id = 12
type = "pwm"
initial = 15000

[[servo]]
id = 17
type = "ax12"
initial = 200
"#;

fn err(tail: &str) -> String {
    let text = format!("{HEAD}{tail}");
    match Scenario::parse(&text, Path::new("specs/bad.toml")) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

/// 1-based line of the first line of `tail` holding `needle`, counted in the whole text.
fn line_of(tail: &str, needle: &str) -> usize {
    let head_lines = HEAD.lines().count();
    let k = tail
        .lines()
        .position(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("{needle:?} not in the tail"));
    head_lines + k + 1
}

fn entries(n: usize) -> String {
    (0..n)
        .map(|k| format!("  [{}, 500, 0],\n", 10 + k))
        .collect()
}

#[test]
fn the_head_alone_is_a_good_spec() {
    Scenario::parse(HEAD, Path::new("specs/good.toml")).expect("parses");
}

#[test]
fn a_move_servos_of_23_servos_is_fine() {
    let tail = format!(
        "\n[[stimulus]]\nat_ms = 10\n[stimulus.move_servos]\ntime_ms = 100\nservos = [\n{}]\n",
        entries(23)
    );
    let s = Scenario::parse(&format!("{HEAD}{tail}"), Path::new("specs/good.toml"))
        .expect("23 servos are the maximum, not beyond it");
    assert_eq!(s.stimuli[0].move_servos.as_ref().unwrap().servos.len(), 23);
}

#[test]
fn a_move_servos_of_24_servos_names_the_line_and_the_rule() {
    let tail = format!(
        "\n[[stimulus]]\nat_ms = 10\n[stimulus.move_servos]\ntime_ms = 100\nservos = [\n{}]\n",
        entries(24)
    );
    let e = err(&tail);
    // The 24th entry is the one too many.
    let line = line_of(&tail, "[33, 500, 0]");
    assert!(e.starts_with(&format!("specs/bad.toml:{line}:")), "{e}");
    assert!(e.contains("a MoveServos holds at most 23 servos"), "{e}");
    assert!(e.contains("24 servos"), "{e}");
    assert!(
        !e.contains("count mismatch"),
        "the protocol encoder's words: {e}"
    );
}

#[test]
fn the_maximum_is_the_protocols() {
    assert_eq!(bus_protocol::instructions::MAX_MOVE_SERVOS, 23);
}

#[test]
fn an_inline_move_servos_of_24_points_at_its_line() {
    let list: Vec<String> = (0..24).map(|k| format!("[{}, 1, 0]", 10 + k)).collect();
    let tail = format!(
        "\n[[stimulus]]\nat_ms = 10\nmove_servos = {{ time_ms = 100, servos = [{}] }}\n",
        list.join(", ")
    );
    let e = err(&tail);
    let line = line_of(&tail, "move_servos");
    assert!(e.starts_with(&format!("specs/bad.toml:{line}:")), "{e}");
    assert!(e.contains("a MoveServos holds at most 23 servos"), "{e}");
}

#[test]
fn a_move_to_a_servo_id_that_cannot_exist() {
    let tail = "\n[[stimulus]]\nat_ms = 10\nmove_servos = { time_ms = 100, servos = [[12, 1, 0], [300, 1, 0]] }\n";
    let e = err(tail);
    assert!(
        e.starts_with(&format!("specs/bad.toml:{}:", line_of(tail, "move_servos"))),
        "{e}"
    );
    assert!(e.contains("servo 300 is not a global servo id"), "{e}");
}

#[test]
fn an_ax12_destination_beyond_its_range() {
    let tail =
        "\n[[stimulus]]\nat_ms = 10\nmove_servos = { time_ms = 100, servos = [[17, 2000, 0]] }\n";
    let e = err(tail);
    assert!(
        e.contains("servo 17 is an AX-12, whose positions are 0 to 1023"),
        "{e}"
    );
}

#[test]
fn stimuli_out_of_order_point_at_the_later_one() {
    let tail =
        "\n[[stimulus]]\nat_ms = 50\nraw = \"A5\"\n\n[[stimulus]]\nat_ms = 10\nraw = \"A5\"\n";
    let e = err(tail);
    let line = line_of(tail, "at_ms = 10");
    assert!(e.starts_with(&format!("specs/bad.toml:{line}:")), "{e}");
    assert!(e.contains("list stimuli in time order"), "{e}");
}

#[test]
fn bad_raw_hex_points_at_the_raw_line() {
    let tail = "\n[[stimulus]]\nat_ms = 10\nraw = \"A5 5G\"\n";
    let e = err(tail);
    assert!(
        e.starts_with(&format!("specs/bad.toml:{}:", line_of(tail, "raw ="))),
        "{e}"
    );
    assert!(e.contains("`5G` is not a hex byte"), "{e}");
}

#[test]
fn a_stimulus_needs_exactly_one_payload() {
    let tail = "\n[[stimulus]]\nat_ms = 10\n";
    let e = err(tail);
    assert!(
        e.starts_with(&format!(
            "specs/bad.toml:{}:",
            line_of(tail, "[[stimulus]]")
        )),
        "{e}"
    );
    assert!(e.contains("exactly one of"), "{e}");
}

#[test]
fn an_arrival_of_a_raw_stimulus_is_refused() {
    let tail = "\n[[stimulus]]\nat_ms = 10\nraw = \"A5\"\n\n[[expect]]\nkind = \"arrival\"\nstimulus = 0\ntolerance_pct = 5.0\nspread_ms = 20.0\n";
    let e = err(tail);
    assert!(
        e.starts_with(&format!(
            "specs/bad.toml:{}:",
            line_of(tail, "stimulus = 0")
        )),
        "{e}"
    );
    assert!(e.contains("stimulus 0 is `raw`"), "{e}");
}

#[test]
fn an_arrival_of_a_stimulus_that_does_not_exist() {
    let tail =
        "\n[[expect]]\nkind = \"arrival\"\nstimulus = 3\ntolerance_pct = 5.0\nspread_ms = 20.0\n";
    let e = err(tail);
    assert!(
        e.starts_with(&format!(
            "specs/bad.toml:{}:",
            line_of(tail, "stimulus = 3")
        )),
        "{e}"
    );
    assert!(e.contains("stimulus 3 does not exist"), "{e}");
}

#[test]
fn an_arrival_of_a_servo_the_plant_does_not_have() {
    let tail = "\n[[stimulus]]\nat_ms = 10\nmove_servos = { time_ms = 100, servos = [[13, 1, 0]] }\n\n[[expect]]\nkind = \"arrival\"\nstimulus = 0\ntolerance_pct = 5.0\nspread_ms = 20.0\n";
    let e = err(tail);
    assert!(
        e.starts_with(&format!(
            "specs/bad.toml:{}:",
            line_of(tail, "stimulus = 0")
        )),
        "{e}"
    );
    assert!(
        e.contains("moves servo 13, which is not in the plant"),
        "{e}"
    );
}

#[test]
fn a_latency_budget_for_a_missing_node() {
    let tail = "\n[[expect]]\nkind = \"latency\"\nnode = \"mf9\"\nmax_us = 500.0\n";
    let e = err(tail);
    assert!(
        e.starts_with(&format!(
            "specs/bad.toml:{}:",
            line_of(tail, "node = \"mf9\"")
        )),
        "{e}"
    );
}

#[test]
fn a_node_name_used_twice_points_at_the_second() {
    let tail = "\n[[node]]\nkind = \"qemu\"\nname = \"mf1\"\nfirmware = \"mf\"\naddress = 3\n";
    let e = err(tail);
    assert!(
        e.starts_with(&format!(
            "specs/bad.toml:{}:",
            line_of(tail, "name = \"mf1\"")
        )),
        "{e}"
    );
    assert!(e.contains("used twice"), "{e}");
}

#[test]
fn a_servo_listed_twice_and_a_servo_on_a_missing_board() {
    let tail = "\n[[servo]]\nid = 12\ntype = \"pwm\"\ninitial = 1\n";
    let e = err(tail);
    assert!(
        e.starts_with(&format!("specs/bad.toml:{}:", line_of(tail, "id = 12"))),
        "{e}"
    );
    assert!(e.contains("listed twice"), "{e}");
    let tail = "\n[[servo]]\nid = 27\ntype = \"ax12\"\ninitial = 1\n";
    let e = err(tail);
    assert!(
        e.starts_with(&format!("specs/bad.toml:{}:", line_of(tail, "id = 27"))),
        "{e}"
    );
    assert!(e.contains("servo 27 belongs to board 2"), "{e}");
}

#[test]
fn load_names_the_file_it_was_given() {
    let path = std::env::temp_dir().join(format!("spec-errors-{}.toml", std::process::id()));
    let tail = format!(
        "\n[[stimulus]]\nat_ms = 10\n[stimulus.move_servos]\ntime_ms = 100\nservos = [\n{}]\n",
        entries(24)
    );
    std::fs::write(&path, format!("{HEAD}{tail}")).unwrap();
    let e = Scenario::load(&path).unwrap_err();
    std::fs::remove_file(&path).unwrap();
    assert!(matches!(e, SpecError::Inconsistent { .. }), "{e:?}");
    assert!(
        e.to_string().starts_with(&format!("{}:", path.display())),
        "{e}"
    );
}

#[test]
fn every_spec_in_specs_loads() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../specs");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 3, "{n} specs in {}", dir.display());
}

/// A PWM servo whose `initial` pulse is not the one the MF firmware starts its first ramp from
/// cannot hold its arrival: the spec loads, with a warning naming the line and the fix.
#[test]
fn a_pwm_initial_the_firmware_does_not_assume_is_warned_about() {
    let good = Scenario::parse(HEAD, Path::new("specs/good.toml")).expect("parses");
    assert!(good.warnings.is_empty(), "{:?}", good.warnings);

    let text = HEAD.replace("initial = 15000", "initial = 12000");
    let s = Scenario::parse(&text, Path::new("specs/pwm.toml")).expect("a warning, not an error");
    let line = text
        .lines()
        .position(|l| l.contains("initial = 12000"))
        .unwrap()
        + 1;
    assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
    let w = &s.warnings[0];
    assert!(w.starts_with(&format!("specs/pwm.toml:{line}:")), "{w}");
    assert!(
        w.contains("servo 12") && w.contains("from 15000") && w.contains("set `initial = 15000`"),
        "{w}"
    );

    // An AX-12 reports its real position: any initial holds.
    let ax = HEAD.replace("initial = 200", "initial = 900");
    let s = Scenario::parse(&ax, Path::new("specs/ax.toml")).unwrap();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
}

/// A native board: its answer delay is required (no default a run could silently depend on),
/// its `board` is one the rig can run natively, its address is an MF's; each error names the
/// field, at its line.
#[test]
fn a_native_board_names_what_it_lacks_or_gets_wrong() {
    let node = |body: &str| format!("\n[[node]]\nkind = \"native\"\nname = \"mf3\"\n{body}");
    let good = node("board = \"mf\"\naddress = 3\nanswer_delay_us = 20\n");
    Scenario::parse(&format!("{HEAD}{good}"), Path::new("specs/good.toml"))
        .expect("a native board next to a QEMU one");

    let at = |tail: &str| format!("specs/bad.toml:{}:", line_of(tail, "name = \"mf3\""));
    let tail = node("board = \"mf\"\naddress = 3\n");
    let e = err(&tail);
    assert!(e.starts_with(&at(&tail)), "{e}");
    assert!(
        e.contains("node mf3: a native board needs `answer_delay_us`"),
        "{e}"
    );

    let tail = node("board = \"servo\"\naddress = 3\nanswer_delay_us = 20\n");
    let e = err(&tail);
    assert!(e.starts_with(&at(&tail)), "{e}");
    assert!(
        e.contains("board = \"servo\": the rig runs natively `mf`, `power`, `ia`"),
        "{e}"
    );

    // A native IA beside the emulated one: two masters.
    let tail = node("board = \"ia\"\naddress = 0\nanswer_delay_us = 5\n");
    let e = err(&tail);
    assert!(e.contains("2 bus masters"), "{e}");

    let tail = node("board = \"power\"\naddress = 3\nanswer_delay_us = 20\n");
    let e = err(&tail);
    assert!(e.starts_with(&at(&tail)), "{e}");
    assert!(
        e.contains("address = 3: the power board's address is fixed, 16"),
        "{e}"
    );

    let tail = node("board = \"mf\"\naddress = 16\nanswer_delay_us = 20\n");
    let e = err(&tail);
    assert!(e.starts_with(&at(&tail)), "{e}");
    assert!(
        e.contains("address = 16: a native mf board's address"),
        "{e}"
    );

    let e = err("\n[[node]]\nkind = \"simulated\"\nname = \"mf3\"\n");
    assert!(
        e.contains("unknown variant `simulated`, expected one of `qemu`, `native`, `emulated-ia`"),
        "{e}"
    );
}

#[test]
fn the_power_table_and_its_orders_name_what_is_wrong() {
    let power_node =
        "\n[[node]]\nkind = \"qemu\"\nname = \"power\"\nfirmware = \"power\"\naddress = 16\n";
    let good = format!("{power_node}\n[power]\nestop = [{{ at_ms = 10, pressed = true }}]\n\n[[expect]]\nkind = \"estop\"\n");
    Scenario::parse(&format!("{HEAD}{good}"), Path::new("specs/good.toml")).expect("a power board");

    // No power board for the table.
    let tail = "\n[power]\nbattery_mv = 16800\n";
    let e = err(tail);
    assert!(
        e.starts_with(&format!("specs/bad.toml:{}:", line_of(tail, "[power]"))),
        "{e}"
    );
    assert!(e.contains("there is no board at address 16"), "{e}");

    // Volts where millivolts are meant, pointed at the field.
    let tail = format!("{power_node}\n[power]\nbattery_mv = 17\n");
    let e = err(&tail);
    assert!(
        e.starts_with(&format!("specs/bad.toml:{}:", line_of(&tail, "battery_mv"))),
        "{e}"
    );
    assert!(e.contains("battery_mv = 17"), "{e}");

    // E-stop changes out of order.
    let tail = format!("{power_node}\n[power]\nestop = [{{ at_ms = 10, pressed = true }}, {{ at_ms = 5, pressed = false }}]\n");
    assert!(err(&tail).contains("list them in time order"));

    // An order and an expectation for the power board, without a [power] table.
    let e = err("\n[[stimulus]]\nat_ms = 1\nset_power = { on = true }\n");
    assert!(e.contains("set_power goes to the power board"), "{e}");
    let e = err("\n[[expect]]\nkind = \"estop\"\n");
    assert!(e.contains("this scenario has no"), "{e}");
}

#[test]
fn a_native_ia_must_sit_at_address_0() {
    let text = "name = \"x\"\nduration_ms = 10\n\n[[node]]\nkind = \"native\"\nname = \"ia\"\nboard = \"ia\"\naddress = 3\nanswer_delay_us = 5\n";
    let e = Scenario::parse(text, Path::new("specs/bad.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("specs/bad.toml:6:"), "{e}");
    assert!(
        e.contains("address = 3: the IA board's address is 0"),
        "{e}"
    );
    Scenario::parse(
        &text.replace("address = 3", "address = 0"),
        Path::new("specs/good.toml"),
    )
    .expect("a native IA alone on its bus");
}
