//! WGSL sources: shared files are prepended to each pipeline's file (one module per pipeline),
//! and every module can be parsed and validated by naga without a device.

/// The shared files, in the order they are prepended.
pub const SHARED: [(&str, &str); 4] = [
    (
        "shared/complex.wgsl",
        include_str!("../../shaders/shared/complex.wgsl"),
    ),
    (
        "shared/facet.wgsl",
        include_str!("../../shaders/shared/facet.wgsl"),
    ),
    (
        "shared/model.wgsl",
        include_str!("../../shaders/shared/model.wgsl"),
    ),
    (
        "shared/sequence.wgsl",
        include_str!("../../shaders/shared/sequence.wgsl"),
    ),
];

/// The pipeline shaders: (name, source without the shared files).
pub const PIPELINES: [(&str, &str); 2] = [
    ("search.wgsl", include_str!("../../shaders/search.wgsl")),
    ("evaluate.wgsl", include_str!("../../shaders/evaluate.wgsl")),
];

/// The full source of a pipeline shader.
pub fn compose(body: &str) -> String {
    let mut out = String::new();
    for (name, src) in SHARED {
        out.push_str(&format!("// ---- {name} ----\n"));
        out.push_str(src);
        out.push('\n');
    }
    out.push_str(body);
    out
}

/// The full source of the search shader (`search.wgsl` after the shared files).
pub fn search_source() -> String {
    compose(PIPELINES[0].1)
}

/// The full source of the model evaluation shader (`evaluate.wgsl` after the shared files).
pub fn evaluate_source() -> String {
    compose(PIPELINES[1].1)
}

/// Why naga rejected a composed module.
#[derive(Debug, thiserror::Error)]
pub enum ShaderError {
    /// The WGSL does not parse.
    #[error("shader {name} does not parse: {message}")]
    Parse {
        /// The name the module was validated under.
        name: String,
        /// naga's diagnostic, rendered against the composed source.
        message: String,
    },
    /// The module parses but fails naga's validation.
    #[error("shader {name} does not validate: {message}")]
    Validate {
        /// The name the module was validated under.
        name: String,
        /// naga's diagnostic, rendered against the composed source.
        message: String,
    },
}

/// Parses and validates a composed module with naga, returning the module and its info.
pub fn validate(
    name: &str,
    source: &str,
) -> Result<(naga::Module, naga::valid::ModuleInfo), ShaderError> {
    let module = naga::front::wgsl::parse_str(source).map_err(|e| ShaderError::Parse {
        name: name.to_string(),
        message: e.emit_to_string(source),
    })?;
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(&module)
    .map_err(|e| ShaderError::Validate {
        name: name.to_string(),
        message: e.emit_to_string(source),
    })?;
    Ok((module, info))
}
