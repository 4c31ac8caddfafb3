//! Compiles `shaders/*.vert` and `shaders/*.frag` (Vulkan GLSL 450) to SPIR-V with naga, so
//! the build needs no external tool and no compiled SPIR-V is committed. naga's SPIR-V writer
//! flips Y by default (`ADJUST_COORDINATE_SPACE`); the shaders are written for Vulkan's
//! conventions, so the flag is removed.

use std::path::{Path, PathBuf};

fn main() {
    // The manifest directory as cargo passes it when the script runs (not as it was when the
    // script was compiled: a build-script binary reused from another checkout would look there).
    let manifest =
        std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| env!("CARGO_MANIFEST_DIR").into());
    let dir = Path::new(&manifest).join("../../shaders");
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap_or_else(|_| ".".into()));
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut entries: Vec<PathBuf> = match std::fs::read_dir(&dir) {
        Ok(rd) => rd.filter_map(|e| e.ok().map(|e| e.path())).collect(),
        Err(e) => panic!("{}: cannot read the shader directory: {e}", dir.display()),
    };
    entries.sort();
    for path in entries {
        let stage = match path.extension().and_then(|e| e.to_str()) {
            Some("vert") => naga::ShaderStage::Vertex,
            Some("frag") => naga::ShaderStage::Fragment,
            _ => continue,
        };
        println!("cargo:rerun-if-changed={}", path.display());
        let spv = compile(&path, stage).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let bytes: Vec<u8> = spv.iter().flat_map(|w| w.to_le_bytes()).collect();
        let target = out.join(format!("{name}.spv"));
        if let Err(e) = std::fs::write(&target, bytes) {
            panic!("{}: cannot write: {e}", target.display());
        }
    }
}

fn compile(path: &Path, stage: naga::ShaderStage) -> Result<Vec<u32>, String> {
    let src = std::fs::read_to_string(path).map_err(|e| format!("cannot read: {e}"))?;
    let module = naga::front::glsl::Frontend::default()
        .parse(&naga::front::glsl::Options::from(stage), &src)
        .map_err(|e| format!("GLSL: {}", e.emit_to_string(&src)))?;
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .map_err(|e| format!("validation: {}", e.emit_to_string(&src)))?;
    let mut options = naga::back::spv::Options::default();
    options
        .flags
        .remove(naga::back::spv::WriterFlags::ADJUST_COORDINATE_SPACE);
    let pipeline = naga::back::spv::PipelineOptions {
        shader_stage: stage,
        entry_point: "main".into(),
    };
    naga::back::spv::write_vec(&module, &info, &options, Some(&pipeline))
        .map_err(|e| format!("SPIR-V: {e}"))
}
