//! Every shader the renderer can compose, and every exported shader, validated with naga:
//! no GPU needed.

use brdf::basis::Basis;
use proto::Form;
use render::codegen::{self, ExportTarget, Lang, Numbers};
use render::fixtures;
use render::material::RenderMaterial;
use render::sampling::{BsdfSampler, Lobe};
use render::shaders::{self, LightLayout};

fn validate_wgsl(src: &str, what: &str) {
    let module = naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("{what}: WGSL parse error:\n{}", e.emit_to_string(src)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("{what}: WGSL validation error: {e:?}\n{src}"));
}

fn validate_glsl(src: &str, what: &str) {
    let mut frontend = naga::front::glsl::Frontend::default();
    let module = frontend
        .parse(
            &naga::front::glsl::Options::from(naga::ShaderStage::Fragment),
            src,
        )
        .unwrap_or_else(|e| {
            panic!(
                "{what}: GLSL parse error:\n{}\n{src}",
                e.emit_to_string(src)
            )
        });
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("{what}: GLSL validation error: {e:?}"));
}

fn materials() -> Vec<(String, RenderMaterial)> {
    let mut out = Vec::new();
    for form in [Form::Curves, Form::Surface, Form::Bezier] {
        for basis in [Basis::Chebyshev, Basis::Bernstein, Basis::Monomial] {
            out.push((
                format!("isf {form:?} {basis:?}"),
                RenderMaterial::Isf(Box::new(fixtures::random_isf(form, basis, 7))),
            ));
        }
    }
    for m in fixtures::analytic_models() {
        out.push((
            format!("analytic {}", m.name()),
            RenderMaterial::Analytic(vec![m]),
        ));
    }
    out.push((
        "analytic two-lobe ggx".into(),
        RenderMaterial::Analytic(fixtures::two_lobe_ggx()),
    ));
    out
}

#[test]
fn every_scene_shader_validates() {
    let layouts = [
        LightLayout {
            directional: 1,
            point: 0,
            env: false,
        },
        LightLayout {
            directional: 0,
            point: 2,
            env: false,
        },
        LightLayout {
            directional: 0,
            point: 0,
            env: true,
        },
        LightLayout {
            directional: 2,
            point: 1,
            env: true,
        },
    ];
    let mut modules: Vec<(String, String)> = materials()
        .into_iter()
        .map(|(name, m)| (name, m.shader_module().expect("module").code))
        .collect();
    modules.push(("measured".into(), shaders::MERL.to_string()));
    // Highlights: one key (replicated, the default) and three distinct keys.
    for preset in ["circle", "clover"] {
        let h = brdf::highlight_asset::preset(preset, 24).expect("preset");
        let module = RenderMaterial::Highlight(std::sync::Arc::new(h))
            .shader_module()
            .expect("module");
        let keys = if preset == "circle" { 1 } else { 3 };
        assert!(
            module
                .code
                .starts_with(&format!("const HL_KEYS: u32 = {keys}u;"))
        );
        let t = module.textures.as_ref().expect("textures");
        assert_eq!(
            (t.curve_rows, t.layer_count, t.curve_width),
            (keys, keys, 24)
        );
        modules.push((format!("highlight {preset}"), module.code));
    }
    let lobes = [
        Lobe::Table,
        Lobe::GgxVisible { alpha: 0.1 },
        Lobe::Beckmann { m: 0.2 },
        Lobe::Phong { exponent: 50.0 },
    ];
    for (name, code) in &modules {
        for layout in layouts {
            validate_wgsl(
                &shaders::object_shader(code, layout, Lobe::Table.wgsl()),
                &format!("{name} {layout:?}"),
            );
        }
    }
    // Every sampling lobe under an environment (the lobe only matters there).
    for lobe in lobes {
        validate_wgsl(
            &shaders::object_shader(&modules[0].1, layouts[2], lobe.wgsl()),
            &format!("{lobe:?} under {:?}", layouts[2]),
        );
    }
    validate_wgsl(&shaders::background_shader(), "background");
    validate_wgsl(shaders::DISPLAY, "display");
}

#[test]
fn scene_shaders_hold_only_what_the_scene_uses() {
    let m = RenderMaterial::Isf(Box::new(fixtures::random_isf(
        Form::Curves,
        Basis::Chebyshev,
        1,
    )));
    let code = m.shader_module().expect("module").code;
    let sun_only = shaders::object_shader(
        &code,
        LightLayout {
            directional: 1,
            point: 0,
            env: false,
        },
        Lobe::Table.wgsl(),
    );
    assert!(!sun_only.contains("env_samples") && !sun_only.contains("light_point"));
    let env_only = shaders::object_shader(
        &code,
        LightLayout {
            directional: 0,
            point: 0,
            env: true,
        },
        Lobe::Table.wgsl(),
    );
    assert!(env_only.contains("env_samples") && !env_only.contains("var<storage, read> lights"));
    // Only the basis in use: Chebyshev code has no Bernstein powers, monomial code no
    // Chebyshev recurrence.
    assert!(!code.contains("px0") && code.contains("2.0 * crby"));
    // A correction only where a channel has one (the fixture's red channel): one shared
    // correction function, with an exponent for red only, and none without corrections.
    assert_eq!(code.matches("fn specula_correction").count(), 1);
    assert!(code.contains("let er") && !code.contains("let eg") && !code.contains("let eb"));
    let mut plain = fixtures::random_isf(Form::Curves, Basis::Chebyshev, 1);
    plain.corrections = [None, None, None];
    let plain = RenderMaterial::Isf(Box::new(plain));
    assert!(
        !plain
            .shader_module()
            .expect("module")
            .code
            .contains("specula_correction")
    );
    let mono = RenderMaterial::Isf(Box::new(fixtures::random_isf(
        Form::Curves,
        Basis::Monomial,
        1,
    )));
    assert!(!mono.shader_module().expect("module").code.contains("crby"));
    // Analytic models carry only their own terms.
    let lambert = codegen::analytic(
        &fixtures::analytic_models()[..1],
        Lang::Wgsl,
        Numbers::Buffer,
    )
    .expect("lambert");
    assert!(!lambert.code.contains("fresnel") && lambert.numbers.len() == 3);
    assert!(!lambert.code.contains("specula_term_"));
    // Two lobes: one function per term, one Fresnel, summed.
    let two = codegen::analytic(&fixtures::two_lobe_ggx(), Lang::Wgsl, Numbers::Buffer)
        .expect("two lobes");
    assert!(
        two.code
            .contains("specula_term_0(l, v) + specula_term_1(l, v)")
    );
    assert_eq!(two.code.matches("fn specula_fresnel").count(), 1);
    assert_eq!(two.numbers.len(), 2 * 8);
    assert!(codegen::analytic(&[], Lang::Wgsl, Numbers::Buffer).is_err());
}

#[test]
fn exported_code_validates_in_every_language_naga_reads() {
    for (name, m) in materials() {
        let wgsl = m.export(ExportTarget::Wgsl, &name).expect("wgsl");
        validate_wgsl(&wgsl, &format!("{name} wgsl export"));
        assert!(
            !wgsl.contains("material_data"),
            "exports are self-contained"
        );
        let glsl = m.export(ExportTarget::Glsl, &name).expect("glsl");
        let wrapped = format!(
            "#version 450\n{glsl}\nlayout(location = 0) out vec4 o_color;\nvoid main() {{ vec4 s = specula_sample(vec3(-0.2, 0.3, 0.8), vec3(0.5, 0.25, 0.75)); o_color = vec4(specula_brdf(vec3(0.3, 0.1, 0.9), vec3(-0.2, 0.3, 0.8)), specula_pdf(s.xyz, vec3(-0.2, 0.3, 0.8))); }}\n"
        );
        validate_glsl(&wrapped, &format!("{name} glsl export"));
        // Only the material's own sampling lobe, and the θ_h table only for the table
        // lobe: an analytic GGX export carries visible-normal sampling and no table.
        let lobe = BsdfSampler::new(&m).lobe();
        assert_eq!(
            glsl.contains("SPECULA_SAMPLING_CDF"),
            lobe == Lobe::Table,
            "{name}: {lobe:?}"
        );
        if name == "analytic ggx" {
            assert!(matches!(lobe, Lobe::GgxVisible { .. }), "{lobe:?}");
            assert!(wgsl.contains("spherical-cap") && !wgsl.contains("Beckmann"));
        }
        let explorer = m
            .export(ExportTarget::BrdfExplorer, &name)
            .expect("brdf explorer");
        let shader = brdf_explorer_shader(&explorer);
        let wrapped = format!(
            "#version 450\n{shader}\nlayout(location = 0) out vec4 o_color;\nvoid main() {{ o_color = vec4(BRDF(vec3(0.3, 0.1, 0.9), vec3(-0.2, 0.3, 0.8), vec3(0.0, 0.0, 1.0), vec3(1.0, 0.0, 0.0), vec3(0.0, 1.0, 0.0)), 1.0); }}\n"
        );
        validate_glsl(&wrapped, &format!("{name} brdf-explorer export"));
        let hlsl = m.export(ExportTarget::Hlsl, &name).expect("hlsl");
        assert!(hlsl.contains("float3 specula_brdf(float3 l, float3 v)"));
        assert!(!hlsl.contains("vec3") && !hlsl.contains("let "));
    }
}

/// The text between `::begin shader` and `::end shader`, as BRDF Explorer reads it.
fn brdf_explorer_shader(file: &str) -> String {
    assert!(
        file.contains("\nanalytic\n"),
        "BRDF Explorer files start with `analytic`"
    );
    let start = file.find("::begin shader").expect("begin shader") + "::begin shader".len();
    let end = file.find("::end shader").expect("end shader");
    assert!(file[start..end].contains("vec3 BRDF( vec3 L, vec3 V, vec3 N, vec3 X, vec3 Y )"));
    file[start..end].to_string()
}
