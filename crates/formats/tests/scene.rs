//! The scene description's JSON: the default kitchen round-trips, and what is not of the
//! documented form is a syntax error naming it, with its position.

use formats::scene::{parse_scene, scene_json};
use scene::{Scene, SceneError, kitchen};

#[test]
fn the_kitchen_round_trips_through_its_json() {
    let spec = kitchen::kitchen();
    let text = scene_json(&spec);
    assert!(
        text.contains("\"version\": 1")
            && text.contains("\"hinge\"")
            && text.contains("\"capsule\"")
    );
    let read = parse_scene(&text).unwrap();
    assert_eq!(read, Scene::from_spec(spec).unwrap());
    assert_eq!(scene_json(read.spec()), text);
}

#[test]
fn json_that_is_not_a_scene_is_named() {
    let base = serde_json::to_value(kitchen::kitchen()).unwrap();
    let with = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v = base.clone();
        edit(&mut v);
        parse_scene(&serde_json::to_string_pretty(&v).unwrap()).unwrap_err()
    };
    let e = with(&|v| {
        v["bodies"][0]["parts"][0]["shape"] = serde_json::json!({"cone": {"radius": 1.0}})
    });
    assert!(
        matches!(&e, SceneError::Syntax(m) if m.contains("cone") && m.contains("line")),
        "{e}"
    );
    let e = with(&|v| v["bodies"][0]["colour"] = "red".into());
    assert!(
        matches!(&e, SceneError::Syntax(m) if m.contains("colour")),
        "{e}"
    );
    let e = with(&|v| {
        v["bodies"][1]["parts"][0]["shape"]["box"] = serde_json::json!({"half_extents": [1.0, 2.0]})
    });
    assert!(matches!(&e, SceneError::Syntax(_)), "{e}");
    // The validation behind the syntax: a negative size, another version.
    let e =
        with(&|v| v["bodies"][1]["parts"][2]["shape"]["box"]["half_extents"][1] = (-0.1).into());
    assert!(e.to_string().contains("dishwasher/back.shape"), "{e}");
    let e = with(&|v| v["version"] = 2.into());
    assert_eq!(
        e,
        SceneError::Version {
            found: 2,
            supported: 1
        }
    );
    assert!(matches!(parse_scene("{"), Err(SceneError::Syntax(_))));
    assert!(matches!(parse_scene(""), Err(SceneError::Syntax(_))));
}
