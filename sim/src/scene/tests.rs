//! Scene loading: every kind of malformed file is refused with a message that
//! names the file and the problem; the shipped scenes load and respect the
//! design constraints of the learning problem.

use super::*;
use proptest::prelude::*;

/// A tiny valid town: w —— c —— e, with the building b north of c.
const TINY: &str = r#"
[map]
width = 100.0
height = 100.0

[[building]]
name = "b"
pos = [50.0, 90.0]

[[entrance]]
name = "w"
pos = [0.0, 50.0]

[[entrance]]
name = "e"
pos = [100.0, 50.0]

[[crossroad]]
name = "c"
pos = [50.0, 50.0]

[[road]]
between = ["w", "c"]

[[road]]
between = ["c", "e"]

[[road]]
between = ["c", "b"]
"#;

/// `TINY` with `from` replaced by `to` (which must occur).
fn tiny_with(from: &str, to: &str) -> String {
    assert!(TINY.contains(from), "fixture lacks {from:?}");
    TINY.replacen(from, to, 1)
}

/// Asserts that `text` is refused with a message containing `needle` and
/// naming the file.
fn refused(text: &str, needle: &str) {
    match Scene::from_toml("bad.toml", text) {
        Ok(_) => panic!("accepted a scene that should fail with {needle:?}"),
        Err(e) => {
            let shown = e.to_string();
            assert_eq!(e.source_name, "bad.toml");
            assert!(shown.starts_with("scene bad.toml: "), "{shown}");
            assert!(
                e.problem.contains(needle),
                "expected {needle:?} in {:?}",
                e.problem
            );
        }
    }
}

#[test]
fn the_tiny_fixture_is_valid_and_ids_go_buildings_entrances_crossroads() {
    let s = Scene::from_toml("dir/tiny.toml", TINY).unwrap();
    assert_eq!(s.name, "tiny", "the name defaults to the file stem");
    let names: Vec<&str> = s.targets.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["b", "w", "e", "c"]);
    for (i, t) in s.targets.iter().enumerate() {
        assert_eq!(t.id, TargetId(i as u16));
    }
    assert_eq!(
        s.robot_start,
        vec![Pos::new(50.0, 50.0)],
        "default: map centre"
    );
    assert_eq!(s.camera_radius, 12.0);
    assert_eq!(s.robot_speed, 2.0);
    let h = &s.humans;
    assert_eq!((h.max_alive, h.spawn_gap), (10, 40));
    assert_eq!(h.spawn_probability, 0.025);
    assert_eq!(h.building_probability, 0.9);
    assert_eq!((h.speed_min, h.speed_max), (0.8, 1.2));
    assert_eq!(h.building_weights, None);
    assert_eq!(s.roads.distance(TargetId(1), TargetId(0)), 90.0);
}

#[test]
fn integers_are_accepted_where_numbers_are_expected() {
    let text = tiny_with("width = 100.0", "width = 100");
    assert_eq!(Scene::from_toml("x", &text).unwrap().width, 100.0);
}

#[test]
fn an_unknown_key_is_refused_by_name() {
    refused(
        &tiny_with("height = 100.0", "height = 100.0\ncolour = 3"),
        "unknown field `colour`",
    );
    refused(&format!("speling = 1\n{TINY}"), "unknown field `speling`");
    refused(
        &tiny_with("name = \"b\"", "name = \"b\"\nheight = 3"),
        "unknown field `height`",
    );
}

#[test]
fn a_toml_syntax_error_is_refused_with_its_line() {
    refused(&tiny_with("[map]", "[map"), "line 2");
    refused("width = = 3", "line 1");
}

#[test]
fn a_missing_required_field_is_refused() {
    refused(&tiny_with("height = 100.0", ""), "missing field `height`");
    refused(&tiny_with("pos = [50.0, 90.0]", ""), "missing field `pos`");
    refused(
        "[[building]]\nname = \"x\"\npos = [1, 1]\n",
        "missing field `map`",
    );
}

#[test]
fn a_non_finite_number_is_refused() {
    refused(
        &tiny_with("width = 100.0", "width = inf"),
        "map.width is not a finite number",
    );
    refused(
        &tiny_with("pos = [50.0, 90.0]", "pos = [nan, 90.0]"),
        "building `b` pos is not a finite number",
    );
    refused(
        &tiny_with("width = 100.0", "width = 1e300"),
        "not a finite number",
    );
}

#[test]
fn a_target_outside_the_map_is_refused() {
    refused(
        &tiny_with("pos = [50.0, 90.0]", "pos = [50.0, 101.0]"),
        "building `b` at (50, 101) is outside the map",
    );
    refused(
        &tiny_with("pos = [50.0, 50.0]", "pos = [-1.0, 50.0]"),
        "crossroad `c` at (-1, 50) is outside the map",
    );
}

#[test]
fn an_entrance_off_the_border_is_refused() {
    refused(
        &tiny_with("pos = [0.0, 50.0]", "pos = [1.5, 50.0]"),
        "entrance `w` at (1.5, 50) is not on the map border",
    );
    // Within 1 m of the border is fine.
    let text = tiny_with("pos = [0.0, 50.0]", "pos = [0.9, 50.0]");
    assert!(Scene::from_toml("x", &text).is_ok());
}

#[test]
fn a_scene_without_building_is_refused() {
    let text = tiny_with("[[building]]\nname = \"b\"\npos = [50.0, 90.0]\n", "")
        .replace("[[road]]\nbetween = [\"c\", \"b\"]\n", "");
    refused(&text, "no building");
}

#[test]
fn fewer_than_two_entrances_are_refused() {
    let text = tiny_with("[[entrance]]\nname = \"e\"\npos = [100.0, 50.0]\n", "")
        .replace("[[road]]\nbetween = [\"c\", \"e\"]\n", "");
    refused(&text, "fewer than 2 entrances (found 1)");
}

#[test]
fn a_road_naming_a_missing_target_is_refused() {
    refused(
        &tiny_with("between = [\"c\", \"b\"]", "between = [\"c\", \"nowhere\"]"),
        "road 3 names a missing target `nowhere`",
    );
}

#[test]
fn a_road_from_a_target_to_itself_is_refused() {
    refused(
        &tiny_with("between = [\"c\", \"b\"]", "between = [\"b\", \"b\"]"),
        "road 3 joins `b` to itself",
    );
}

#[test]
fn duplicate_target_names_are_refused_across_kinds() {
    refused(
        &tiny_with("name = \"c\"", "name = \"b\""),
        "duplicate target name `b`",
    );
}

#[test]
fn duplicate_roads_are_refused_in_either_direction() {
    refused(
        &format!("{TINY}\n[[road]]\nbetween = [\"b\", \"c\"]\n"),
        "duplicate road between `b` and `c`",
    );
}

#[test]
fn a_target_no_road_reaches_is_refused() {
    refused(
        &tiny_with("[[road]]\nbetween = [\"c\", \"b\"]\n", ""),
        "no road reaches target `b`",
    );
}

#[test]
fn a_disconnected_road_graph_is_refused() {
    // Two crossroads joined only to each other.
    let text = format!(
        "{TINY}\n[[crossroad]]\nname = \"x\"\npos = [10.0, 10.0]\n[[crossroad]]\nname = \"y\"\npos = [20.0, 10.0]\n[[road]]\nbetween = [\"x\", \"y\"]\n"
    );
    refused(
        &text,
        "the road graph is not connected: `x`, `y` cannot be reached from `w`",
    );
}

#[test]
fn non_positive_sizes_and_speeds_are_refused() {
    refused(
        &tiny_with("width = 100.0", "width = 0.0"),
        "map.width must be greater than 0",
    );
    refused(
        &tiny_with("height = 100.0", "height = -5.0"),
        "map.height must be greater than 0",
    );
    refused(
        &format!("{TINY}\n[robots]\ncamera_radius = 0\n"),
        "robots.camera_radius must be greater than 0",
    );
    refused(
        &format!("{TINY}\n[robots]\nspeed = -1\n"),
        "robots.speed must be greater than 0",
    );
}

#[test]
fn probabilities_outside_zero_one_are_refused() {
    refused(
        &format!("{TINY}\n[humans]\nspawn_probability = 1.5\n"),
        "humans.spawn_probability is a probability",
    );
    refused(
        &format!("{TINY}\n[humans]\nbuilding_probability = -0.1\n"),
        "humans.building_probability is a probability",
    );
}

#[test]
fn a_bad_human_speed_range_is_refused() {
    refused(
        &format!("{TINY}\n[humans]\nspeed = [1.5, 1.2]\n"),
        "humans.speed: min 1.5 is greater than max 1.2",
    );
    refused(
        &format!("{TINY}\n[humans]\nspeed = [0.0, 1.2]\n"),
        "humans.speed min must be greater than 0",
    );
    refused(
        &format!("{TINY}\n[humans]\nspeed = [1.0]\n"),
        "invalid length 1",
    );
}

#[test]
fn bad_building_weights_are_refused() {
    refused(
        &format!("{TINY}\n[humans]\nbuilding_weights = [1, 2]\n"),
        "humans.building_weights has 2 entries but there are 1 buildings",
    );
    refused(
        &format!("{TINY}\n[humans]\nbuilding_weights = [-1]\n"),
        "humans.building_weights[0] is negative",
    );
    refused(
        &format!("{TINY}\n[humans]\nbuilding_weights = [0]\n"),
        "all zero",
    );
}

#[test]
fn max_alive_zero_is_refused() {
    refused(
        &format!("{TINY}\n[humans]\nmax_alive = 0\n"),
        "humans.max_alive is 0",
    );
}

#[test]
fn bad_robot_start_points_are_refused() {
    refused(
        &format!("{TINY}\n[robots]\nstart = []\n"),
        "robots.start is empty",
    );
    refused(
        &format!("{TINY}\n[robots]\nstart = [[10, 10], [10, 200]]\n"),
        "robots.start[1] = (10, 200) is outside the map",
    );
}

#[test]
fn an_empty_name_is_refused() {
    refused(&format!("name = \"\"\n{TINY}"), "name is empty");
    refused(
        &tiny_with("name = \"c\"", "name = \" \""),
        "a crossroad has an empty name",
    );
}

#[test]
fn a_missing_file_is_refused_with_its_path() {
    let e = Scene::load("/nonexistent/town.toml").unwrap_err();
    assert_eq!(e.source_name, "/nonexistent/town.toml");
    assert!(e.problem.contains("cannot read the file"), "{}", e.problem);
}

#[test]
fn a_scene_loads_from_a_path() {
    let dir = std::env::temp_dir().join(format!("imarl-sim-scene-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("village.toml");
    std::fs::write(&path, TINY).unwrap();
    let s = Scene::load(path.to_str().unwrap()).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(s.name, "village");
}

#[test]
fn an_unknown_builtin_name_is_refused() {
    let e = Scene::builtin("harbour").unwrap_err();
    assert!(e.problem.contains("training, testing"), "{}", e.problem);
}

#[test]
fn the_fingerprint_is_stable_and_sees_every_change() {
    let a = Scene::from_toml("tiny", TINY).unwrap();
    let b = Scene::from_toml("tiny", TINY).unwrap();
    assert_eq!(a.fingerprint(), b.fingerprint());
    let moved = Scene::from_toml("tiny", &tiny_with("[50.0, 90.0]", "[50.0, 90.5]")).unwrap();
    let renamed = Scene::from_toml("tiny", &TINY.replace("\"b\"", "\"bb\"")).unwrap();
    let slower = Scene::from_toml("tiny", &format!("{TINY}\n[robots]\nspeed = 1.9\n")).unwrap();
    let other = Scene::from_toml("other", TINY).unwrap();
    for s in [&moved, &renamed, &slower, &other] {
        assert_ne!(a.fingerprint(), s.fingerprint());
    }
}

/// Both shipped scenes load and keep the constraints the learning problem
/// relies on (see the brief in `sim/SCENES.md`).
#[test]
fn both_shipped_scenes_load_and_respect_the_design_constraints() {
    for (name, buildings) in [("training", 5), ("testing", 4)] {
        let s = Scene::load(name).unwrap();
        assert_eq!(s.name, name);
        assert_eq!(s.buildings().count(), buildings, "{name}");
        let entrances = s.entrances().count();
        let crossroads = s.targets_of(TargetKind::Crossroad).count();
        assert!(
            (3..=4).contains(&entrances),
            "{name}: {entrances} entrances"
        );
        assert!(
            (3..=4).contains(&crossroads),
            "{name}: {crossroads} crossroads"
        );
        assert!((10..=12).contains(&s.targets.len()), "{name}");
        assert_eq!(s.robot_start.len(), 1, "{name}: one launch point");
        for b in s.buildings() {
            for t in &s.targets {
                if t.id != b.id {
                    let d = (t.pos - b.pos).norm();
                    assert!(
                        d >= 3.0 * s.camera_radius,
                        "{name}: {} near {} ({d} m)",
                        b.name,
                        t.name
                    );
                }
            }
            for e in s.entrances() {
                let route = s.roads.distance(e.id, b.id);
                assert!(
                    (80.0..=200.0).contains(&route),
                    "{name}: {} -> {} is {route} m",
                    e.name,
                    b.name
                );
            }
        }
        assert_eq!(super::rules::violations(&s), Vec::<String>::new(), "{name}");
        assert_eq!(Scene::builtin(name).unwrap(), s);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn random_text_never_panics(text in "\\PC{0,200}") {
        let _ = Scene::from_toml("fuzz", &text);
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let _ = Scene::from_toml("fuzz", &String::from_utf8_lossy(&bytes));
    }

    /// Random edits of a valid file reach the validator, not only the parser.
    #[test]
    fn random_edits_of_a_valid_scene_never_panic(
        edits in proptest::collection::vec((any::<prop::sample::Index>(), "[-0-9.a-z\\[\\]\" =\n,]{0,3}"), 1..4)
    ) {
        let mut text = TINY.to_string();
        for (at, insert) in &edits {
            let mut i = at.index(text.len() + 1);
            while !text.is_char_boundary(i) {
                i -= 1;
            }
            let end = (i + insert.len().min(2)).min(text.len());
            let end = (end..=text.len()).find(|&e| text.is_char_boundary(e)).unwrap_or(text.len());
            text.replace_range(i..end, insert);
        }
        let _ = Scene::from_toml("fuzz", &text);
    }
}

/// The complete example in `sim/SCENES.md` is a valid scene.
#[test]
fn the_documented_example_scene_is_valid() {
    let doc = include_str!("../../SCENES.md");
    let start = doc.find("```toml\n").expect("an example") + "```toml\n".len();
    let end = start + doc[start..].find("```").unwrap();
    let s = Scene::from_toml("SCENES.md example", &doc[start..end]).unwrap();
    assert_eq!(s.name, "village");
    assert_eq!(s.buildings().count(), 2);
    assert_eq!(s.humans.building_weights, Some(vec![2.0, 1.0]));
}

/// `humans.spawn_probability = 0` and `humans.building_probability = 0` are
/// valid scenes (a bridge without humans, a town of passers-by) but refused
/// for a run that waits for entries, with the key named.
#[test]
fn a_scene_without_entries_is_refused_for_a_run_that_waits_for_them() {
    for (key, value) in [("spawn_probability", "0"), ("building_probability", "0.0")] {
        let path =
            std::env::temp_dir().join(format!("imarl-no-entry-{key}-{}.toml", std::process::id()));
        std::fs::write(&path, format!("{TINY}\n[humans]\n{key} = {value}\n")).unwrap();
        let name = path.to_str().unwrap();
        let scene = Scene::load(name).unwrap();
        let why = scene.no_entry().expect("no entry can happen");
        assert!(why.starts_with(&format!("humans.{key} is 0")), "{why}");
        let e = Scene::load_for_entries(name).unwrap_err();
        std::fs::remove_file(&path).ok();
        assert_eq!(e.source_name, name);
        assert!(e.problem.contains(&format!("humans.{key} is 0")), "{e}");
        assert!(e.problem.contains("--ticks"), "{e}");
    }
    assert_eq!(Scene::builtin("training").unwrap().no_entry(), None);
    assert!(Scene::load_for_entries("testing").is_ok());
}

#[test]
fn a_spawn_gap_no_tick_count_can_pass_is_refused() {
    refused(
        &format!("{TINY}\n[humans]\nspawn_gap = {}\n", u64::MAX),
        "humans.spawn_gap is 18446744073709551615",
    );
}

#[test]
fn walkers_too_slow_to_move_in_f32_are_refused() {
    // 1e-6 m/tick rounds away at 100 m (an f32 ulp there is 7.6e-6 m).
    refused(
        &format!("{TINY}\n[humans]\nspeed = [1e-6, 1.0]\n"),
        "humans.speed min 0.000001 m/tick is too slow to move on a 100 m map",
    );
    assert!(Scene::from_toml(
        "ok.toml",
        &format!("{TINY}\n[humans]\nspeed = [0.001, 0.001]\n")
    )
    .is_ok());
}

#[test]
fn a_building_no_entrance_reaches_is_refused() {
    // A building on a road of its own, with a crossroad, apart from the town.
    let text = format!(
        "{TINY}\n[[building]]\nname = \"far\"\npos = [90.0, 90.0]\n[[crossroad]]\nname = \"z\"\npos = [90.0, 10.0]\n[[road]]\nbetween = [\"far\", \"z\"]\n"
    );
    refused(&text, "`far`, `z` cannot be reached from `w`");
}

/// One scene per way a user could get one key or block of the training scene
/// wrong: every numeric value set to 0, −1, NaN, ±inf, 1e-30, 1e30, ½×, 2×,
/// 10×; every position moved to a corner, off the map, onto another target;
/// every target or road dropped.
fn mutations_of(text: &str) -> Vec<(String, String)> {
    let lines: Vec<&str> = text.lines().collect();
    let with_line = |i: usize, new: &str| {
        let mut l = lines.clone();
        l[i] = new;
        l.join("\n")
    };
    let mut out = Vec::new();
    let positions: Vec<&str> = lines
        .iter()
        .filter(|l| l.starts_with("pos = "))
        .copied()
        .collect();
    for (i, line) in lines.iter().enumerate() {
        let Some((key, value)) = line.split_once(" = ") else {
            continue;
        };
        let value = value.split('#').next().unwrap().trim();
        if let Ok(v) = value.parse::<f64>() {
            let probability = key.ends_with("probability");
            let mut values: Vec<String> = ["0", "-1", "nan", "inf", "-inf", "1e30"]
                .map(String::from)
                .into();
            if !probability {
                values.push("1e-30".into());
            }
            for f in [0.5, 2.0, 10.0] {
                values.push(if value.contains('.') {
                    format!("{:?}", v * f)
                } else {
                    format!("{}", (v * f) as u64)
                });
            }
            if key == "spawn_gap" || key == "max_alive" {
                values.push(u64::MAX.to_string());
            }
            for new in values {
                out.push((
                    format!("{key} = {new}"),
                    with_line(i, &format!("{key} = {new}")),
                ));
            }
        } else if key == "speed" && value.starts_with('[') {
            for new in [
                "[0.0, 0.0]",
                "[1e-30, 1e-30]",
                "[1.2, 0.8]",
                "[5.0, 5.0]",
                "[0.8, 1e30]",
                "[nan, 1.0]",
            ] {
                out.push((
                    format!("speed = {new}"),
                    with_line(i, &format!("speed = {new}")),
                ));
            }
        } else if key == "start" || key == "pos" {
            let mut values: Vec<String> =
                ["[0.0, 0.0]", "[-1.0, 5.0]", "[1e9, 1e9]", "[200.0, 200.0]"]
                    .map(String::from)
                    .into();
            values.extend(
                positions
                    .iter()
                    .map(|p| p.trim_start_matches("pos = ").to_string()),
            );
            if key == "start" {
                values = vec![
                    "[]".into(),
                    "[[-1.0, -1.0]]".into(),
                    "[[0.0, 0.0], [200.0, 200.0]]".into(),
                ];
            }
            for new in values {
                out.push((
                    format!("line {} {key} = {new}", i + 1),
                    with_line(i, &format!("{key} = {new}")),
                ));
            }
        }
    }
    // Drop each block: a target or a road.
    for (i, line) in lines.iter().enumerate() {
        if line.starts_with("[[") {
            let end = (i + 1..lines.len())
                .find(|&j| lines[j].starts_with('['))
                .unwrap_or(lines.len());
            let mut l = lines.clone();
            let dropped: Vec<&str> = l.drain(i..end).collect();
            out.push((format!("without {}", dropped.join(" ")), l.join("\n")));
        }
    }
    out
}

/// Every mutation of a valid scene is either refused with the file named, or
/// accepted and then a human enters a building within 100 000 ticks (the
/// shipped scene's first entry comes within a few hundred), or accepted as a
/// scene without entries that `no_entry` names, and then none ever happens.
#[test]
fn every_mutation_of_a_valid_scene_is_refused_or_has_entries() {
    let text = include_str!("../../scenes/training.toml");
    let mutations = mutations_of(text);
    assert!(mutations.len() > 150, "only {} mutations", mutations.len());
    let (mut refused, mut ran, mut without) = (0, 0, 0);
    for (what, mutated) in &mutations {
        let scene = match Scene::from_toml("mutated.toml", mutated) {
            Err(e) => {
                assert!(
                    e.to_string().starts_with("scene mutated.toml: "),
                    "{what}: {e}"
                );
                assert!(!e.problem.is_empty(), "{what}");
                refused += 1;
                continue;
            }
            Ok(s) => std::sync::Arc::new(s),
        };
        let no_entry = scene.no_entry();
        let mut world = crate::World::new(scene, 7, 3);
        let limit = if no_entry.is_some() { 20_000 } else { 100_000 };
        while world.entered() == 0 && world.tick() < limit {
            world.step();
        }
        match no_entry {
            None => {
                assert!(
                    world.entered() > 0,
                    "{what}: accepted, but no entry in {limit} ticks"
                );
                ran += 1;
            }
            Some(why) => {
                assert_eq!(world.entered(), 0, "{what}: {why}, yet a human entered");
                without += 1;
            }
        }
    }
    assert!(
        refused > 50 && ran > 50 && without >= 2,
        "{refused} refused, {ran} ran, {without} without entries"
    );
}
