//! Versions that are true: the version picked is the one shown and edited, and every
//! save, revert, rename, retag, archive and restore is one new version with its note.

use super::*;

/// The library answers clicks and every view says which version it shows: a thumbnail
/// click selects (and frames) its item, the grid wraps so that every item shows, the
/// count has its plural, a version picked in the list is the one the viewer opens,
/// revert, rename and retag each make one new version with a note, the curve editor and
/// the highlight editor save with the note typed, and a highlight edited from an older
/// version saves on top of that version.
#[test]
fn versions_are_true_and_the_library_answers_clicks() {
    let dir = std::env::temp_dir().join(format!("specula-studio-v-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let (_runtime, url) = common::start_server(&dir, true);
    let api = client::Client::new(&url, None);
    // Enough items for two rows of the grid.
    for k in 0..4 {
        api.create_highlight(&proto::NewHighlight {
            name: Some(format!("extra-{k}")),
            tags: Some(vec!["extra".into(), "shiny".into()]),
            preset: Some("petals".into()),
            ..Default::default()
        })
        .expect("highlight");
    }
    let studio = Studio::new(client::Client::new(&url, None));
    let mut harness = Harness::builder()
        .with_size(egui::vec2(1100.0, 720.0))
        .build_ui_state(|ui, studio: &mut Studio| studio.show(ui), studio);
    wait(&mut harness, "the demo library", |s| {
        s.materials.len() >= 4 && s.highlights.len() >= 7
    });
    let total = harness.state().visible_items().len();
    assert!(total >= 11, "{total} items");
    harness.get_by_label(&format!("{total} items"));
    // Every item shows, left of the detail panel.
    let panel_left = harness.get_by_label("Details").rect().min.x;
    for g in harness.state().visible_items() {
        let cell = harness
            .get_by_label(&format!("Thumbnail of {}", g.name))
            .rect();
        assert!(
            cell.max.x <= panel_left && cell.max.y <= 720.0,
            "{} is cut off at {cell:?} (the panel starts at x = {panel_left})",
            g.name
        );
    }
    type_into(&mut harness, "Search", "clover");
    harness.get_by_label("1 item");
    harness.state_mut().search.clear();
    harness.run_ok();

    // A thumbnail click selects its item.
    click_then(
        &mut harness,
        "Thumbnail of demo-clover",
        "the clover's details",
        |s| matches!(&s.detail, Some(Detail::Highlight(h)) if h.name == "demo-clover"),
    );
    assert!(harness.state().selected.is_some());

    // An analytic material has no curves to edit: the button is disabled.
    harness
        .get_by_label("Thumbnail of demo-red-plastic-ggx")
        .click();
    wait(
        &mut harness,
        "the analytic material's details",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.name == "demo-red-plastic-ggx"),
    );
    harness.get_by_label("Edit curves").click();
    harness.run_ok();
    assert_eq!(harness.state().tab, Tab::Library);

    // A second version made elsewhere; the Studio shows v2, then v1 when picked.
    let gold = harness
        .state()
        .materials
        .iter()
        .find(|m| m.name == "demo-gold-ggx")
        .expect("gold")
        .id
        .clone();
    let v1 = api.material(&gold, None).expect("v1");
    api.patch_material(
        &gold,
        &proto::MaterialPatch {
            description: Some("edited elsewhere".into()),
            note: Some("a description".into()),
            ..Default::default()
        },
    )
    .expect("v2");
    harness.get_by_label("Reload").click();
    wait(&mut harness, "the reload", |s| {
        s.materials
            .iter()
            .any(|m| m.id == gold && m.latest_version == 2)
    });
    click_then(
        &mut harness,
        "Thumbnail of demo-gold-ggx",
        "gold v2",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.id == gold && m.version == 2),
    );
    harness.get_by_label("version 2 of 2");
    harness.get_by_label("note: a description");
    click_then(
        &mut harness,
        "v1",
        "gold v1",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.version == 1),
    );
    harness.get_by_label("View in 3-D").click();
    wait(&mut harness, "v1 in the viewer", |s| {
        s.tab == Tab::Viewer
            && s.viewer
                .subject
                .as_ref()
                .is_some_and(|v| v.id == gold && v.version == 1)
    });
    harness.get_by_label_contains("version 1 of 2");

    // Revert to v1: version 3 is v1's document, with a note.
    harness.get_by_label("Library").click();
    harness.run_ok();
    click_then(
        &mut harness,
        "Revert to v1",
        "the revert",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.version == 3),
    );
    let v3 = api.material(&gold, None).expect("v3");
    assert_eq!(v3.note, "revert to v1");
    assert_eq!(v3.document, v1.document);
    assert_eq!(
        v3.report, v1.report,
        "the fit report comes back with the fit"
    );

    // Rename and retag, the tag completed from the library's tags; the rename saves
    // with the note typed, the retag (no note typed) with a default one.
    harness.state_mut().detail_fields.name = "gold, renamed".into();
    harness.run_ok();
    type_into(&mut harness, "Version note", "a clearer name");
    click_then(
        &mut harness,
        "Rename",
        "the rename",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.version == 4),
    );
    let v4 = api.material(&gold, None).expect("v4");
    assert_eq!(
        (v4.name.as_str(), v4.note.as_str()),
        ("gold, renamed", "a clearer name")
    );
    assert_eq!(
        harness.state().detail_fields.note,
        "",
        "the note went with its save"
    );
    harness.state_mut().detail_fields.tags = "demo, metal, shi".into();
    harness.run_ok();
    harness.get_by_label("shiny").click();
    harness.run_ok();
    assert_eq!(harness.state().detail_fields.tags, "demo, metal, shiny, ");
    click_then(
        &mut harness,
        "Set tags",
        "the retag",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.version == 5),
    );
    let v5 = api.material(&gold, None).expect("v5");
    assert_eq!(v5.tags, ["demo", "metal", "shiny"]);
    assert_eq!(v5.note, "tags changed");

    // The curve editor opens the version shown and saves with the note typed.
    click_then(
        &mut harness,
        "v1",
        "gold v1 again",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.version == 1),
    );
    harness.get_by_label("Edit curves").click();
    wait(&mut harness, "the curve editor on v1", |s| {
        s.curves
            .as_ref()
            .is_some_and(|c| c.opened_version == 1 && c.base_version == 5 && c.preview.is_some())
    });
    type_into(&mut harness, "Version note", "warmer rim");
    assert_eq!(
        harness.state().curves.as_ref().map(|c| c.note.as_str()),
        Some("warmer rim")
    );
    harness.get_by_label("Save curves").click();
    wait(&mut harness, "the saved curves", |s| {
        s.curves
            .as_ref()
            .and_then(|c| c.status.as_deref())
            .is_some_and(|t| t.starts_with("Saved as version 6"))
    });
    assert_eq!(api.material(&gold, None).expect("v6").note, "warmer rim");
    // The weight slider has a sane speed: 26 px change a weight by less than 2×.
    let slider = harness.get_by_label("r weight").rect();
    let at = slider.left_center() + egui::vec2(60.0, 0.0);
    drag(&mut harness, at, at);
    let w_at = harness
        .state()
        .curves
        .as_ref()
        .expect("editor")
        .curves(0)
        .1
        .weight;
    drag(&mut harness, at, at + egui::vec2(26.0, 0.0));
    let w_moved = harness
        .state()
        .curves
        .as_ref()
        .expect("editor")
        .curves(0)
        .1
        .weight;
    let ratio = w_moved / w_at;
    assert!(
        (1.2..2.0).contains(&ratio),
        "26 px moved the weight from {w_at} to {w_moved}"
    );

    // A highlight: edit and save with a note, then edit v1 and save on top of it.
    harness.get_by_label("Library").click();
    harness.run_ok();
    click_then(
        &mut harness,
        "Thumbnail of demo-smiley",
        "the smiley",
        |s| matches!(&s.detail, Some(Detail::Highlight(h)) if h.name == "demo-smiley"),
    );
    let smiley = harness
        .state()
        .detail
        .as_ref()
        .map(|d| d.item().id)
        .expect("id");
    harness.get_by_label("Edit this highlight").click();
    harness.run_ok();
    harness.get_by_label("Sharper").click();
    harness.run_ok();
    type_into(&mut harness, "Version note", "sharper");
    harness.get_by_label("Save to library").click();
    wait(&mut harness, "the save", |s| s.saved.is_some());
    let h2 = api.highlight(&smiley, None).expect("h2");
    assert_eq!((h2.version, h2.note.as_str()), (2, "sharper"));
    assert!(
        harness.state().editor.edits.is_empty(),
        "a second save sends only new edits"
    );
    harness.get_by_label("Library").click();
    harness.run_ok();
    click_then(
        &mut harness,
        "Thumbnail of demo-smiley",
        "smiley v2",
        |s| matches!(&s.detail, Some(Detail::Highlight(h)) if h.version == 2),
    );
    click_then(
        &mut harness,
        "v1",
        "smiley v1",
        |s| matches!(&s.detail, Some(Detail::Highlight(h)) if h.version == 1),
    );
    harness.get_by_label("Edit this highlight").click();
    harness.run_ok();
    assert_eq!(harness.state().editor.revert_to, Some(1));
    // Nothing moves when the editor's render lands: a click aimed at Save while it
    // rendered used to hit the result image instead, and the save never happened.
    let save_at = harness.get_by_label("Save to library").rect();
    wait(&mut harness, "the editor's render", |s| {
        s.editor.preview.is_some() && s.editor.render_ms.is_some()
    });
    assert_eq!(harness.get_by_label("Save to library").rect(), save_at);
    harness.get_by_label("Glossier").click();
    harness.run_ok();
    harness.get_by_label("Save to library").click();
    wait(&mut harness, "the save on v1", |s| {
        s.editor.revert_to.is_none() && s.editor.edits.is_empty()
    });
    let h3 = api.highlight(&smiley, None).expect("h3");
    assert_eq!((h3.version, h3.base_version), (3, 1));

    // An analytic material's parameters move live and save as a new version.
    harness.get_by_label("Library").click();
    harness.run_ok();
    click_then(
        &mut harness,
        "Thumbnail of demo-red-plastic-ggx",
        "the analytic material",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.name == "demo-red-plastic-ggx"),
    );
    let ggx = harness
        .state()
        .detail
        .as_ref()
        .map(|d| d.item().id)
        .expect("id");
    let alpha_of = |m: &proto::Material| match &m.document {
        proto::MaterialDocument::Analytic(a) => match a.lobes[0].get("alpha") {
            Some(proto::ParamValue::Scalar(v)) => *v,
            other => panic!("alpha is {other:?}"),
        },
        proto::MaterialDocument::Isf(_) => panic!("not analytic"),
    };
    let alpha_before = alpha_of(&api.material(&ggx, None).expect("ggx"));
    click_then(&mut harness, "View in 3-D", "the sliders", |s| {
        s.tab == Tab::Viewer && s.viewer.analytic.is_some() && s.viewer.spp_shown > 0
    });
    // No ISF plot is offered for an analytic model (it used to answer a 400).
    for plot in ["ISF heat map", "Boundary curves"] {
        use egui_kittest::kittest::NodeT as _;
        assert!(
            harness.get_by_label(plot).accesskit_node().is_disabled(),
            "{plot} is offered for an analytic material"
        );
    }
    let renders = harness.state().viewer.renders;
    let slider = harness.get_by_label("alpha").rect();
    drag(
        &mut harness,
        slider.left_center() + egui::vec2(10.0, 0.0),
        slider.left_center() + egui::vec2(80.0, 0.0),
    );
    wait(&mut harness, "a render of the edit", |s| {
        s.viewer.renders > renders
    });
    type_into(&mut harness, "Version note", "rougher");
    click_then(
        &mut harness,
        "Save parameters",
        "the saved parameters",
        |s| {
            s.viewer
                .analytic
                .as_ref()
                .and_then(|a| a.status.as_deref())
                .is_some_and(|t| t.starts_with("Saved as version 2"))
        },
    );
    let saved = api.material(&ggx, None).expect("ggx v2");
    assert_eq!(saved.note, "rougher");
    assert!(
        (alpha_of(&saved) - alpha_before).abs() > 1e-4,
        "alpha moved from {alpha_before} to {}",
        alpha_of(&saved)
    );

    // Archive: out of the grid, still shown by id; restore brings it back.
    harness.get_by_label("Library").click();
    harness.run_ok();
    click_then(
        &mut harness,
        "Thumbnail of demo-red-plastic-ggx",
        "the analytic material again",
        |s| matches!(&s.detail, Some(Detail::Material(m)) if m.id == ggx && m.version == 2),
    );
    click_then(&mut harness, "Archive", "the archive", |s| {
        matches!(&s.detail, Some(Detail::Material(m)) if m.version == 3 && m.archived)
            && !s.materials.iter().any(|m| m.id == ggx)
    });
    harness.get_by_label("archived: not in the library list");
    let archived = api.material(&ggx, None).expect("still read by id");
    assert!(archived.archived);
    assert_eq!(archived.note, "archived");
    assert!(
        api.materials(None, None)
            .expect("list")
            .iter()
            .all(|m| m.id != ggx)
    );
    click_then(&mut harness, "Restore to the library", "the restore", |s| {
        matches!(&s.detail, Some(Detail::Material(m)) if m.version == 4 && !m.archived)
            && s.materials.iter().any(|m| m.id == ggx)
    });
    assert_eq!(api.material(&ggx, None).expect("v4").note, "restored");
    let _ = std::fs::remove_dir_all(&dir);
}
