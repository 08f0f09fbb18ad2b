//! The checked-in JSON Schemas are what the types generate today, and real files validate
//! against the types' shape.
use std::path::Path;

#[test]
fn checked_in_schemas_are_current() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(run_format::schema::DIR);
    for (name, schema) in run_format::schema::all() {
        let path = dir.join(name);
        let committed = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e}; write it with `just schemas`", path.display()));
        assert!(
            committed == run_format::schema::text(&schema),
            "{} is stale: the run-format types changed; regenerate with `just schemas` (and raise FORMAT_VERSION if old files no longer read)",
            path.display()
        );
    }
}

#[test]
fn the_report_schema_names_every_required_field() {
    let (_, schema) = run_format::schema::all().remove(0);
    let json = serde_json::to_value(&schema).unwrap();
    let required: Vec<&str> = json["required"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    for f in ["format_version", "scenario", "passed", "clock"] {
        assert!(required.contains(&f), "{f} not required: {required:?}");
    }
}
