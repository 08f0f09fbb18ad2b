//! `rig size ELF...`: flash and static RAM of board images, checked against their budgets.
use std::path::PathBuf;
use std::process::ExitCode;

use object::{Object, ObjectSection, SectionFlags};

/// Arguments of `rig size`.
#[derive(clap::Args)]
pub struct SizeArgs {
    /// Board images; the budget is chosen by file name (`ia`, `mf`: 128 KB flash / 32 KB RAM;
    /// `power`: 32 KB / 8 KB).
    #[arg(required = true)]
    pub elves: Vec<PathBuf>,
}

/// The LPC1769's two AHB SRAM banks (`.ahbram`): counted apart from the RAM budget, which is
/// the local SRAM that also holds the stack.
const AHB_SRAM: std::ops::Range<u64> = 0x2007_C000..0x2008_4000;

/// Flash and RAM budgets of a board image, bytes.
fn budget(name: &str) -> (u64, u64) {
    match name {
        "power" => (32 * 1024, 8 * 1024),
        _ => (128 * 1024, 32 * 1024),
    }
}

pub fn run(args: SizeArgs) -> Result<ExitCode, String> {
    let mut ok = true;
    println!(
        "{:<40} {:>9} {:>9} {:>9} {:>9}",
        "image", "flash", "budget", "ram", "budget"
    );
    for path in &args.elves {
        let bytes =
            std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let elf = object::File::parse(&*bytes)
            .map_err(|e| format!("{} is not an ELF: {e}", path.display()))?;
        let (mut flash, mut ram, mut ahb) = (0u64, 0u64, 0u64);
        for section in elf.sections() {
            let SectionFlags::Elf { sh_flags } = section.flags() else {
                continue;
            };
            if sh_flags & u64::from(object::elf::SHF_ALLOC) == 0 {
                continue;
            }
            let in_ram = section.address() >= 0x1000_0000;
            let has_bits = section.kind() != object::SectionKind::UninitializedData;
            if AHB_SRAM.contains(&section.address()) {
                // The LPC1769's AHB banks: apart from the local SRAM and its stack.
                ahb += section.size();
            } else if in_ram {
                ram += section.size();
            }
            // Initialised RAM sections (.data) also occupy flash: their load image.
            if has_bits && (!in_ram || section.name() == Ok(".data")) {
                flash += section.size();
            }
        }
        let name = path
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned());
        let (flash_max, ram_max) = budget(&name);
        let ahb_max = AHB_SRAM.end - AHB_SRAM.start;
        let fits = flash <= flash_max && ram <= ram_max && ahb <= ahb_max;
        ok &= fits;
        println!(
            "{:<40} {:>9} {:>9} {:>9} {:>9} {}{}",
            path.display().to_string(),
            flash,
            flash_max,
            ram,
            ram_max,
            if fits { "ok" } else { "OVER BUDGET" },
            if ahb > 0 {
                format!(" (+ {ahb} bytes in the AHB SRAM banks, of {ahb_max})")
            } else {
                String::new()
            }
        );
    }
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
