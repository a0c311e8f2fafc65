//! Shaders parse and validate with naga without a device, and Rust agrees with WGSL on struct
//! sizes, field offsets, binding numbers and access.

use std::mem::{offset_of, size_of};

use rrfit::gpu::WORKGROUP_SIZE;
use rrfit::gpu::shaders;
use rrfit::model::gpu::{CHANNEL_PER_POINT, GpuPoint};
use rrfit::search::gpu::layout::*;

fn search_module() -> naga::Module {
    shaders::validate("search.wgsl", &shaders::search_source())
        .expect("search.wgsl validates")
        .0
}

#[test]
fn every_shader_parses_and_validates() {
    for (name, body) in shaders::PIPELINES {
        shaders::validate(name, &shaders::compose(body)).unwrap_or_else(|e| panic!("{e}"));
    }
    // The shared files must be valid on their own too (in dependency order).
    let mut acc = String::new();
    for (name, src) in shaders::SHARED {
        acc.push_str(src);
        shaders::validate(name, &acc).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn a_broken_shader_is_reported_with_its_name() {
    let err = shaders::validate("broken.wgsl", "fn f() -> f32 { return 1u; }").unwrap_err();
    assert!(err.to_string().contains("broken.wgsl"), "{err}");
}

/// (name, size, member names and offsets) of a WGSL struct, from naga's layouter.
fn wgsl_struct(module: &naga::Module, name: &str) -> (u32, Vec<(String, u32)>) {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    let (handle, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("struct {name} in search.wgsl"));
    let naga::TypeInner::Struct { members, .. } = &ty.inner else {
        panic!("{name} is not a struct");
    };
    let fields = members
        .iter()
        .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
        .collect();
    (layouter[handle].size, fields)
}

macro_rules! rust_fields {
    ($t:ty, $($f:ident),*) => {
        vec![$((stringify!($f).to_string(), offset_of!($t, $f) as u32)),*]
    };
}

#[test]
fn gpu_point_matches_wgsl() {
    let (size, fields) = wgsl_struct(&search_module(), "GpuPoint");
    assert_eq!(size as usize, size_of::<GpuPoint>());
    assert_eq!(
        fields,
        rust_fields!(
            GpuPoint,
            cos_ti,
            sin_ti,
            cos_ts,
            sin_ts,
            cos_ps,
            sin_ps,
            tan2_th,
            ln_1p_tan2,
            ln_cos_sum2,
            cos_td,
            ln_g_sigma,
            ln_x,
            ln_diffuse_scale,
            channel,
            x_pp_vacuum,
            x_pp_conductor,
            cos_2td,
            ln_sigma,
            k_ss_s,
            k_ss_p,
            k_sp_s,
            k_sp_p,
            k_ps_s,
            k_ps_p,
            k_pp_s,
            k_pp_p,
            x_vac_ss,
            x_cond_ss,
            x_vac_sp,
            x_cond_sp,
            x_vac_ps,
            x_cond_ps,
            x_vac_pp,
            x_cond_pp
        )
    );
}

#[test]
fn config_and_best_match_wgsl() {
    let module = search_module();
    let (size, fields) = wgsl_struct(&module, "Config");
    assert_eq!(size as usize, size_of::<GpuConfig>());
    assert_eq!(
        fields,
        rust_fields!(
            GpuConfig, n_points, base, count, seed, bits_shape, bits_index, wg_x, pad0, sampled,
            map_a, map_b
        )
    );
    let (size, fields) = wgsl_struct(&module, "Best");
    assert_eq!(size as usize, size_of::<GpuBest>());
    assert_eq!(fields, rust_fields!(GpuBest, delta, index, rho_d, rho_s));
}

#[test]
fn bindings_match_wgsl() {
    let module = search_module();
    let expect = [
        ("config", BINDING_CONFIG, None),
        ("points", BINDING_POINTS, Some(false)),
        ("fit", BINDING_FIT, Some(false)),
        ("t_index", BINDING_T_INDEX, Some(true)),
        ("t_shape", BINDING_T_SHAPE, Some(true)),
        ("best", BINDING_BEST, Some(true)),
        ("scored", BINDING_SCORED, Some(true)),
    ];
    check_bindings(&module, &expect, &STORAGE_BINDINGS);
}

#[test]
fn overrides_have_the_ids_rust_uses() {
    let module = search_module();
    let expect = [
        ("CHANNEL", OVERRIDE_CHANNEL),
        ("MODEL", OVERRIDE_MODEL),
        ("CONVENTION", OVERRIDE_CONVENTION),
        ("HAS_DIFFUSE", OVERRIDE_HAS_DIFFUSE),
        ("WRITE_ALL", OVERRIDE_WRITE_ALL),
        ("MAP_CODES", OVERRIDE_MAP_CODES),
    ];
    check_overrides(&module, &expect);
}

#[test]
fn evaluator_structs_bindings_and_overrides_match_wgsl() {
    use rrfit::model::gpu::evaluate::*;
    let module = shaders::validate("evaluate.wgsl", &shaders::evaluate_source())
        .expect("evaluate.wgsl validates")
        .0;
    let (size, _) = wgsl_struct(&module, "GpuPoint");
    assert_eq!(size as usize, size_of::<GpuPoint>());
    let (size, fields) = wgsl_struct(&module, "EvalConfig");
    assert_eq!(size as usize, size_of::<GpuEvalConfig>());
    assert_eq!(
        fields,
        rust_fields!(GpuEvalConfig, n_params, n_points, wg_x, _pad)
    );
    let (size, fields) = wgsl_struct(&module, "EvalParams");
    assert_eq!(size as usize, size_of::<GpuEvalParams>());
    assert_eq!(
        fields,
        rust_fields!(
            GpuEvalParams,
            rho_d,
            rho_s,
            s,
            q,
            n_minus_1,
            kappa,
            _pad0,
            _pad1
        )
    );
    let (size, fields) = wgsl_struct(&module, "EvalOut");
    assert_eq!(size as usize, size_of::<GpuEvalOut>());
    assert_eq!(fields, rust_fields!(GpuEvalOut, ln_f, ln_q, ln_d, _pad));

    let expect = [
        ("config", EVAL_BINDING_CONFIG, None),
        ("points", EVAL_BINDING_POINTS, Some(false)),
        ("params", EVAL_BINDING_PARAMS, Some(false)),
        ("results", EVAL_BINDING_RESULTS, Some(true)),
    ];
    check_bindings(&module, &expect, &EVAL_STORAGE_BINDINGS);

    let expect = [
        ("CHANNEL", EVAL_OVERRIDE_CHANNEL),
        ("MODEL", EVAL_OVERRIDE_MODEL),
        ("CONVENTION", EVAL_OVERRIDE_CONVENTION),
    ];
    check_overrides(&module, &expect);
}

/// Every binding of `module` is one of `expect` (name, number, writable; None for the config,
/// a read-only storage buffer that the layout's config entry binds), in group 0, with the
/// access that `storage` (the Rust bind layout) gives.
fn check_bindings(
    module: &naga::Module,
    expect: &[(&str, u32, Option<bool>)],
    storage: &[(u32, bool)],
) {
    let mut seen = 0;
    for (_, var) in module.global_variables.iter() {
        let Some(binding) = &var.binding else {
            continue;
        };
        let name = var.name.as_deref().unwrap_or("");
        let (_, number, writable) = expect
            .iter()
            .find(|(n, _, _)| *n == name)
            .unwrap_or_else(|| panic!("unexpected binding {name}"));
        assert_eq!(binding.group, 0, "{name}");
        assert_eq!(binding.binding, *number, "{name}");
        match (var.space, writable) {
            // Read-only storage, not uniform: lavapipe inlines uniform values into its shaders
            // and recompiles the search for every new config (15-25 ms a dispatch).
            (naga::AddressSpace::Storage { access }, None) => {
                assert!(!access.contains(naga::StorageAccess::STORE), "{name}");
            }
            (naga::AddressSpace::Storage { access }, Some(w)) => {
                assert_eq!(access.contains(naga::StorageAccess::STORE), *w, "{name}");
                assert!(storage.contains(&(*number, *w)), "{name}");
            }
            other => panic!("{name}: unexpected address space {other:?}"),
        }
        seen += 1;
    }
    assert_eq!(seen, expect.len());
    assert_eq!(storage.len() + 1, expect.len());
}

/// The module's overrides are exactly `expect` (name, the key Rust passes, i.e. the @id).
fn check_overrides(module: &naga::Module, expect: &[(&str, &str)]) {
    let ids: Vec<(String, u16)> = module
        .overrides
        .iter()
        .map(|(_, o)| {
            (
                o.name.clone().unwrap_or_default(),
                o.id.expect("every override has an @id"),
            )
        })
        .collect();
    assert_eq!(ids.len(), expect.len());
    for &(name, key) in expect {
        let id = ids.iter().find(|(n, _)| n == name).map(|(_, i)| *i);
        assert_eq!(id.map(|i| i.to_string()).as_deref(), Some(key), "{name}");
    }
}

/// The value of a module-scope `const` of a WGSL module (a literal), as f64.
fn wgsl_const(module: &naga::Module, name: &str) -> f64 {
    let (_, c) = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("the shader has no const {name}"));
    match module.global_expressions[c.init] {
        naga::Expression::Literal(naga::Literal::F32(v)) => f64::from(v),
        naga::Expression::Literal(naga::Literal::U32(v)) => f64::from(v),
        ref e => panic!("const {name} is not an f32 or u32 literal: {e:?}"),
    }
}

#[test]
fn constants_shared_by_wgsl_and_rust_agree() {
    use rrfit::model::brdf;
    use rrfit::search::cpu;
    let search = search_module();
    let evaluate = shaders::validate("evaluate.wgsl", &shaders::evaluate_source())
        .expect("evaluate.wgsl validates")
        .0;
    // The workgroup size: the shaders' consts, every entry point, and the search's grouping.
    assert_eq!(wgsl_const(&search, "WG"), f64::from(WORKGROUP_SIZE));
    assert_eq!(wgsl_const(&evaluate, "EVAL_WG"), f64::from(WORKGROUP_SIZE));
    assert_eq!(rrfit::search::WORKGROUP, u64::from(WORKGROUP_SIZE));
    for module in [&search, &evaluate] {
        for ep in &module.entry_points {
            assert_eq!(ep.workgroup_size, [WORKGROUP_SIZE, 1, 1], "{}", ep.name);
        }
    }
    assert_eq!(
        wgsl_const(&search, "CHANNEL_PER_POINT"),
        f64::from(CHANNEL_PER_POINT)
    );
    assert_eq!(
        wgsl_const(&evaluate, "EVAL_CHANNEL_PER_POINT"),
        f64::from(CHANNEL_PER_POINT)
    );
    assert_eq!(
        wgsl_const(&search, "SCALE_PASSES"),
        f64::from(cpu::SCALE_PASSES)
    );
    // f32 constants hold the Rust f64 value rounded to f32.
    let f32_consts = [
        ("SCALE_IRLS_FLOOR", cpu::SCALE_IRLS_FLOOR),
        ("SCALE_DAMPING", brdf::SCALE_DAMPING),
        ("SCALE_TINY", brdf::SCALE_TINY),
        ("SCALE_STEP_MAX", brdf::SCALE_STEP_MAX),
        ("SCALE_COLLINEAR", brdf::SCALE_COLLINEAR),
        ("EXP_ARG_MAX", brdf::EXP_ARG_MAX),
    ];
    for (name, v) in f32_consts {
        assert_eq!(wgsl_const(&search, name), f64::from(v as f32), "{name}");
    }
}
