//! Writes `specs/protocol.md` from the instruction table and `spec/protocol.template.md`
//! (`bus_protocol::spec::render_markdown`); the test `spec::tests::spec_is_current` checks it.
//! Run by `just specs`
//! (`cargo run -p bus-protocol --features std --example write_protocol_spec`).

const SPEC_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../specs/protocol.md");

fn main() {
    let rendered = bus_protocol::spec::render_markdown();
    let path = std::path::Path::new(SPEC_PATH);
    let current = std::fs::read_to_string(path).unwrap_or_default();
    if current == rendered {
        println!("specs/protocol.md: up to date");
    } else {
        std::fs::write(path, rendered).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        println!("specs/protocol.md: written");
    }
}
