//! The target descriptions: the checked-in YAML is what `gen_target` makes from the freshly
//! built flash algorithms (UPDATE_SPECS=1, as `just bless` sets, rewrites it), it loads into
//! probe-rs, its memory maps are the datasheets', and its entry points are where the ELF has
//! them.
mod support;

use object::{Object, ObjectSection, ObjectSymbol};
use probe_rs::flashing::FlashAlgorithm;
use rig_probe::{gen_target, target, Chip, MemoryLayout};

fn checked_in(chip: Chip) -> std::path::PathBuf {
    support::root().join(format!("rig/probe/targets/{}.yaml", chip.family()))
}

#[test]
fn checked_in_descriptions_are_what_the_generator_makes_from_the_built_algorithms() {
    let generated: Vec<(Chip, String)> = Chip::ALL
        .into_iter()
        .map(|chip| {
            let elf = std::fs::read(support::algo(chip.algorithm())).unwrap();
            (chip, gen_target::family_yaml(chip, &elf).unwrap())
        })
        .collect();
    if std::env::var_os("UPDATE_SPECS").is_some() {
        for (chip, yaml) in &generated {
            std::fs::write(checked_in(*chip), yaml).unwrap();
        }
    }
    for (chip, yaml) in &generated {
        let path = checked_in(*chip);
        let on_disk = std::fs::read_to_string(&path).unwrap();
        let (built, recorded) = (
            gen_target::recorded_compiler(yaml),
            gen_target::recorded_compiler(&on_disk),
        );
        if built != recorded {
            // Another compiler makes other bytes: the checked-in description is not wrong for
            // it, only not reproducible here. The entry-point test still checks this build.
            eprintln!(
                "{}: the algorithm here was built by {built:?}, the description's by {recorded:?}: bytes not compared (regenerate with `just bless` to make it this compiler's)",
                path.display()
            );
            continue;
        }
        assert!(
            &on_disk == yaml,
            "{} is not what `rig probe gen-target` makes from the built {} algorithm: regenerate it with `just bless` (UPDATE_SPECS=1) and review the diff",
            path.display(),
            chip.algorithm()
        );
        // What the crate embeds is that file (after a regeneration, the next build embeds it).
        assert_eq!(
            chip.target_yaml(),
            on_disk,
            "rig-probe embeds an older {}: rebuild",
            path.display()
        );
    }
}

#[test]
fn descriptions_load_into_probe_rs_with_the_datasheet_memory_maps() {
    let lpc1769 = MemoryLayout::of(Chip::Lpc1769).unwrap();
    assert_eq!(lpc1769.flash, vec![0..0x8_0000]);
    assert_eq!(
        lpc1769.ram,
        vec![0x1000_0000..0x1000_8000, 0x2007_C000..0x2008_4000]
    );
    let lpc1347 = MemoryLayout::of(Chip::Lpc1347).unwrap();
    assert_eq!(lpc1347.flash, vec![0..0x1_0000]);
    assert_eq!(
        lpc1347.ram,
        vec![
            0x1000_0000..0x1000_2000,
            0x2000_0000..0x2000_0800,
            0x2000_4000..0x2000_4800
        ]
    );
    for chip in Chip::ALL {
        let t = target::target(chip).unwrap();
        assert_eq!(t.name, chip.name());
        assert_eq!(t.flash_algorithms.len(), 1);
        assert_eq!(t.flash_algorithms[0].name, chip.algorithm());
    }
}

#[test]
fn entry_points_are_where_the_algorithm_elf_has_them() {
    for chip in Chip::ALL {
        let bytes = std::fs::read(support::algo(chip.algorithm())).unwrap();
        let elf = object::File::parse(&*bytes).unwrap();
        let code = elf.section_by_name("PrgCode").unwrap();
        // The description the generator makes from this build (the checked-in one, when the
        // compiler is the same: the golden test says so).
        let mut registry = probe_rs::config::Registry::new();
        registry
            .add_target_family_from_yaml(&gen_target::family_yaml(chip, &bytes).unwrap())
            .unwrap();
        let t = registry.get_target_by_name(chip.name()).unwrap();
        let raw = &t.flash_algorithms[0];
        assert_eq!(
            raw.load_address,
            Some(code.address()),
            "{chip}: load address"
        );
        assert_eq!(
            raw.instructions,
            code.data().unwrap(),
            "{chip}: instructions"
        );
        let symbol = |name: &str| {
            elf.symbols()
                .find(|s| s.name() == Ok(name))
                .unwrap_or_else(|| panic!("{chip}: no {name} in the algorithm"))
                .address()
                & !1
        };
        for (name, offset) in [
            ("Init", raw.pc_init.unwrap()),
            ("UnInit", raw.pc_uninit.unwrap()),
            ("ProgramPage", raw.pc_program_page),
            ("EraseSector", raw.pc_erase_sector),
            ("EraseChip", raw.pc_erase_all.unwrap()),
        ] {
            assert_eq!(code.address() + offset, symbol(name), "{chip}: {name}");
        }
        // The sectors and page size the algorithm declares (FlashDevice) are the chip's.
        let props = &raw.flash_properties;
        let flash = &MemoryLayout::of(chip).unwrap().flash[0];
        assert_eq!(&props.address_range, flash, "{chip}: flash range");
        assert_eq!(props.page_size, 0x400);
        let sectors: Vec<(u64, u64)> = props.sectors.iter().map(|s| (s.address, s.size)).collect();
        match chip {
            Chip::Lpc1769 => assert_eq!(sectors, vec![(0, 0x1000), (0x1_0000, 0x8000)]),
            Chip::Lpc1347 => assert_eq!(sectors, vec![(0, 0x1000)]),
        }
    }
}

#[test]
fn probe_rs_places_the_algorithm_its_buffers_and_stack_below_the_iap_rom_ram() {
    for chip in Chip::ALL {
        let t = target::target(chip).unwrap();
        let algo = FlashAlgorithm::assemble_from_raw_with_core(&t.flash_algorithms[0], "main", &t)
            .unwrap();
        // The local SRAM at 0x1000_0000; the IAP ROM uses its top 32 bytes.
        let sram = &MemoryLayout::of(chip).unwrap().ram[0];
        let iap = sram.end - 32;
        assert!(
            algo.load_address >= sram.start,
            "{chip}: {:#x}",
            algo.load_address
        );
        assert!(
            algo.stack_top <= iap,
            "{chip}: stack top {:#x}",
            algo.stack_top
        );
        for &buffer in &algo.page_buffers {
            assert!(
                sram.start <= buffer && buffer + 0x400 <= iap,
                "{chip}: buffer {buffer:#x}"
            );
        }
        let code_end = algo.load_address + 4 * algo.instructions.len() as u64;
        assert!(
            code_end <= algo.page_buffers[0],
            "{chip}: code overlaps its buffers"
        );
        assert!(algo.pc_init.unwrap() >= algo.load_address);
        assert_eq!(algo.stack_size, u64::from(rig_probe::algo::STACK_SIZE));
    }
}
