//! The hand-written shaders use the layout that Rust declares and declare none of their own:
//! no bindings, no host structs, no slot constants, no slot written as a number; every
//! constant they name is generated, and every binding and slot the layout defines is used.
//! (That each module compiles in f64 and f32 is `kernels::every_shader_compiles_in_both_precisions`.)

use std::collections::BTreeSet;

use spherocyl_gpu::Precision;
use spherocyl_gpu::layout::{
    Buf, BufferPlan, Ctl, DeviceLimits, Extent, ProbeBuf, STRUCTS, args, flag, obs, pair_out, probe_in, probe_out, row,
};
use spherocyl_gpu::shader::{PROBE_FILES, STEP_FILES, probe_prelude, step_prelude};

/// The arrays indexed by named slots.
const SLOT_ARRAYS: [&str; 8] = ["flags", "obs_part", "obs_sys", "pout", "rown", "dispatch_args", "probe_in", "probe_out"];

/// `src` without its `//` comments.
fn code(src: &str) -> String {
    src.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n")
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Word(String),
    Punct(char),
}

fn tokens(src: &str) -> Vec<Token> {
    let mut out = Vec::new();
    let mut word = String::new();
    for ch in code(src).chars() {
        if ch.is_ascii_alphanumeric() || ch == '_' || (ch == '.' && word.starts_with(|c: char| c.is_ascii_digit())) {
            word.push(ch);
            continue;
        }
        if !word.is_empty() {
            out.push(Token::Word(std::mem::take(&mut word)));
        }
        if !ch.is_whitespace() {
            out.push(Token::Punct(ch));
        }
    }
    if !word.is_empty() {
        out.push(Token::Word(word));
    }
    out
}

fn is_number(w: &str) -> bool {
    w.starts_with(|c: char| c.is_ascii_digit())
}

/// Names declared at any level by `const`, `alias`, `struct`, `fn` or `var` (with or without
/// an address space).
fn declared(src: &str) -> BTreeSet<String> {
    let t = tokens(src);
    let mut names = BTreeSet::new();
    let mut k = 0;
    while k < t.len() {
        if let Token::Word(w) = &t[k]
            && matches!(w.as_str(), "const" | "alias" | "struct" | "fn" | "var")
        {
            let mut j = k + 1;
            if w == "var" && t.get(j) == Some(&Token::Punct('<')) {
                while j < t.len() && t[j] != Token::Punct('>') {
                    j += 1;
                }
                j += 1;
            }
            if let Some(Token::Word(name)) = t.get(j) {
                names.insert(name.clone());
            }
        }
        k += 1;
    }
    names
}

/// Every identifier `src` uses.
fn words(src: &str) -> BTreeSet<String> {
    tokens(src)
        .into_iter()
        .filter_map(|t| match t {
            Token::Word(w) if !is_number(&w) => Some(w),
            _ => None,
        })
        .collect()
}

/// Index expressions of `src` for each of `arrays`: `name[...]`, and the index (first
/// argument) of the accessors of a split buffer, `name_ld(...)` and `name_st(..., v)`.
fn index_expressions(src: &str, arrays: &[&str]) -> Vec<(String, Vec<Token>)> {
    let t = tokens(src);
    let mut out = Vec::new();
    for k in 0..t.len() {
        let Token::Word(w) = &t[k] else { continue };
        let accessor = w.strip_suffix("_ld").or_else(|| w.strip_suffix("_st"));
        let (array, open, close) = match (arrays.contains(&w.as_str()), accessor) {
            (true, _) => (w.as_str(), '[', ']'),
            (false, Some(a)) if arrays.contains(&a) => (a, '(', ')'),
            _ => continue,
        };
        if t.get(k + 1) != Some(&Token::Punct(open)) {
            continue;
        }
        let (mut depth, mut j) = (1, k + 2);
        let mut inner = Vec::new();
        while j < t.len() {
            match t[j] {
                Token::Punct(c) if c == open => depth += 1,
                Token::Punct(c) if c == close => depth -= 1,
                Token::Punct(',') if depth == 1 && open == '(' => break,
                _ => {}
            }
            if depth == 0 {
                break;
            }
            inner.push(t[j].clone());
            j += 1;
        }
        out.push((array.to_string(), inner));
    }
    out
}

fn all_caps(w: &str) -> bool {
    w.len() > 1 && w.starts_with(|c: char| c.is_ascii_uppercase()) && w.chars().all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
}

/// Name, generated prelude and hand-written files of a module.
type Module = (&'static str, String, Vec<(&'static str, &'static str)>);

fn extent() -> Extent {
    Extent { particles: 1000, systems: 2, cells: 300, ku: 16, kl: 16, largest: 600 }
}

fn modules() -> [Module; 3] {
    // A plan that splits every splittable buffer, to check its accessors too.
    let small = DeviceLimits { binding_bytes: 40_000, ..DeviceLimits::NVIDIA_VULKAN };
    let split = BufferPlan::new(&extent(), Precision::F64, &small).unwrap();
    assert!(Buf::ALL.iter().filter(|b| b.splittable()).all(|&b| split.parts(b).count > 1));
    [
        ("step", step_prelude(&BufferPlan::unsplit(&extent(), Precision::F64)), STEP_FILES.to_vec()),
        ("step (split)", step_prelude(&split), STEP_FILES.to_vec()),
        ("probe", probe_prelude(Precision::F64), PROBE_FILES.to_vec()),
    ]
}

#[test]
fn every_shader_file_belongs_to_a_module_as_it_is_on_disk() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".wgsl"))
        .collect();
    on_disk.sort();
    let mut listed: Vec<String> = STEP_FILES.iter().chain(&PROBE_FILES).map(|f| f.0.to_string()).collect();
    listed.sort();
    listed.dedup();
    assert_eq!(on_disk, listed, "a shader file that no module includes");
    for (name, src) in STEP_FILES.iter().chain(&PROBE_FILES) {
        assert_eq!(std::fs::read_to_string(dir.join(name)).unwrap(), *src, "{name}");
    }
}

#[test]
fn hand_written_shaders_declare_no_binding_struct_or_slot_of_the_layout() {
    let layout_structs: Vec<&str> = STRUCTS.iter().map(|s| s.name).collect();
    for (module, prelude, files) in modules() {
        let generated = declared(&prelude);
        for name in &layout_structs {
            assert!(module == "probe" || generated.contains(*name), "the prelude declares struct {name}");
        }
        for (file, src) in files {
            let c = code(src);
            assert!(!c.contains("@binding(") && !c.contains("@group("), "{file}: a binding written by hand");
            // A split buffer only through its accessors.
            for b in Buf::ALL.iter().filter(|b| b.splittable()) {
                let name = b.def().name;
                let direct = words(src).into_iter().any(|w| w == name || w.strip_prefix(name).is_some_and(|r| r.starts_with('_') && r[1..].chars().all(|c| c.is_ascii_digit())));
                assert!(!direct, "{file}: `{name}` named directly (use {name}_ld / {name}_st)");
            }
            let mine = declared(src);
            for name in &layout_structs {
                assert!(!mine.contains(*name), "{file}: struct {name} is the layout's");
            }
            let twice: Vec<_> = mine.intersection(&generated).collect();
            assert!(twice.is_empty(), "{file} ({module}): declares what the prelude generates: {twice:?}");
        }
    }
}

#[test]
fn slot_arrays_are_indexed_by_named_slots_never_by_numbers() {
    for (file, src) in STEP_FILES.iter().chain(&PROBE_FILES) {
        for (array, index) in index_expressions(src, &SLOT_ARRAYS) {
            let numbers: Vec<_> = index.iter().filter(|t| matches!(t, Token::Word(w) if is_number(w))).collect();
            assert!(numbers.is_empty(), "{file}: {array}[...] holds the number(s) {numbers:?}: name the slot in the layout");
        }
    }
}

#[test]
fn every_constant_a_shader_names_is_generated() {
    for (module, prelude, files) in modules() {
        let generated = declared(&prelude);
        for (file, src) in files {
            let unknown: Vec<_> = words(src).into_iter().filter(|w| all_caps(w) && !generated.contains(w)).collect();
            assert!(unknown.is_empty(), "{file} ({module}): {unknown:?} are not in the generated prelude");
        }
    }
}

#[test]
fn every_binding_and_slot_of_the_layout_is_used() {
    let uses = |files: &[(&str, &str)]| -> BTreeSet<String> { files.iter().flat_map(|f| words(f.1)).collect() };
    let step = uses(&STEP_FILES);
    for b in Buf::ALL.iter().map(|b| b.def()).chain([Ctl::Control.def()]) {
        let accessed = [format!("{}_ld", b.name), format!("{}_st", b.name)].iter().any(|a| step.contains(a));
        assert!(step.contains(b.name) || accessed, "the step module never uses the binding `{}`", b.name);
    }
    let probe = uses(&PROBE_FILES);
    for b in ProbeBuf::ALL {
        assert!(probe.contains(b.def().name), "the probe never uses `{}`", b.def().name);
    }
    // `dispatch_args` is a single record: no shader needs its length.
    let slots = |prefix: &str, len: &str, names: Vec<&str>, used: &BTreeSet<String>| {
        assert!(used.contains(len) || len == args::TABLE.len_name, "{len} unused");
        for n in names {
            assert!(used.contains(&format!("{prefix}{n}")), "slot {prefix}{n} unused by the shaders");
        }
    };
    let names = |s: &[spherocyl_gpu::layout::Slot<()>]| s.iter().map(|s| s.name).collect::<Vec<_>>();
    slots(flag::TABLE.prefix, flag::TABLE.len_name, flag::TABLE.slots.iter().map(|s| s.name).collect(), &step);
    slots(obs::TABLE.prefix, obs::TABLE.len_name, obs::TABLE.slots.iter().map(|s| s.name).collect(), &step);
    slots(row::TABLE.prefix, row::TABLE.len_name, names(row::TABLE.slots), &step);
    slots(pair_out::TABLE.prefix, pair_out::TABLE.len_name, names(pair_out::TABLE.slots), &step);
    slots(args::TABLE.prefix, args::TABLE.len_name, names(args::TABLE.slots), &step);
    slots(probe_in::TABLE.prefix, probe_in::TABLE.len_name, names(probe_in::TABLE.slots), &probe);
    slots(probe_out::TABLE.prefix, probe_out::TABLE.len_name, names(probe_out::TABLE.slots), &probe);
}

#[test]
fn the_prelude_declares_the_layout_in_both_precisions() {
    for p in [Precision::F64, Precision::F32] {
        let pre = step_prelude(&BufferPlan::unsplit(&Extent { ku: 24, kl: 24, ..extent() }, p));
        assert!(pre.contains(&format!("alias real = {};", p.name())));
        assert!(pre.contains("@group(0) @binding(0) var<storage, read> sys: array<System>;"), "{pre}");
        assert!(pre.contains(&format!("const OBS: u32 = {}u;", obs::LEN)));
        assert!(pre.contains("fn obs_reduced_by_max(c: u32) -> bool { return c == OBS_MAX_OVERLAP || c == OBS_BAD; }"));
        assert!(pre.contains("var<uniform> ctl: Control;"));
        let n_bindings = pre.matches("@binding(").count();
        assert_eq!(n_bindings, Buf::ALL.len() + 1);
    }
}
