//! Text labels in ParaHome's style ("a person opening the microwave"), with varied phrasings
//! and the hand named where it matters. The full template list is [`TEMPLATES`] (and
//! docs/data.md), so a reader can see exactly what the model was taught to follow.
use super::sequence::{Action, HandUse};
use super::trajectory::GaitKind;
use crate::object::ObjectCategory;
use crate::rng::SplitMix64;

/// Sentence templates. `{obj}` is an object phrase, `{hand}` a hand phrase (possibly empty),
/// `{approach}` an approach phrase (possibly empty).
pub const TEMPLATES: &[(&str, &[&str])] = &[
    (
        "open",
        &[
            "a person {approach}opens {obj}{hand}",
            "a person opening {obj}{hand}",
            "someone {approach}pulls {obj} open{hand}",
            "a person {approach}opens the door of {obj}{hand}",
            "the person opens {obj}{hand}",
        ],
    ),
    (
        "close",
        &[
            "a person {approach}closes {obj}{hand}",
            "a person closing {obj}{hand}",
            "someone {approach}shuts {obj}{hand}",
            "the person pushes {obj} closed{hand}",
        ],
    ),
    (
        "open_close",
        &[
            "a person {approach}opens {obj} and closes it again{hand}",
            "a person opening and closing {obj}{hand}",
            "someone opens {obj}, waits a moment and shuts it{hand}",
        ],
    ),
    (
        "take_out",
        &[
            "a person {approach}opens {obj}, takes something out and closes it{hand}",
            "a person taking something out of {obj}{hand}",
            "someone gets something from {obj}{hand}",
        ],
    ),
    (
        "put_in",
        &[
            "a person {approach}opens {obj}, puts something in and closes it{hand}",
            "a person putting something into {obj}{hand}",
            "someone places an item in {obj}{hand}",
        ],
    ),
];

/// Hand phrases.
pub const HAND_PHRASES: &[(&str, &[&str])] = &[
    ("left", &[" with the left hand", " using the left hand", " with the left hand"]),
    ("right", &[" with the right hand", " using the right hand", " with the right hand"]),
    ("both", &[" with both hands", " using both hands", " with two hands"]),
];

/// Approach phrases (used when the walk to the object is long).
pub const APPROACH_PHRASES: &[&str] =
    &["walks over and ", "walks up and ", "goes over and ", "approaches and "];

/// Locomotion templates; `{gait}` is a gait verb phrase and `{path}` a path phrase.
pub const LOCOMOTION_TEMPLATES: &[&str] =
    &["a person {gait}{path}", "someone {gait}{path}", "the person {gait}{path}"];

fn pick<'a>(rng: &mut SplitMix64, xs: &'a [&'a str]) -> &'a str {
    xs[(rng.next_u64() % xs.len() as u64) as usize]
}

fn lookup<'a>(table: &'a [(&'a str, &'a [&'a str])], key: &str) -> &'a [&'a str] {
    table.iter().find(|(k, _)| *k == key).map(|(_, v)| *v).unwrap_or(&[])
}

/// A sentence for an interaction. The hand is named always for left and both hands and most
/// of the time for the right hand (the default hand, which people often leave unsaid).
pub fn interaction_text(
    rng: &mut SplitMix64,
    action: Action,
    category: &str,
    hands: HandUse,
    long_approach: bool,
) -> String {
    let template = pick(rng, lookup(TEMPLATES, action.name()));
    let objs = ObjectCategory::from_name(category).map(|c| c.info().phrases).unwrap_or(&[]);
    let obj_owned = format!("the {}", category.replace('_', " "));
    let obj = if objs.is_empty() { obj_owned.as_str() } else { pick(rng, objs) };
    let name_hand = match hands {
        HandUse::Right => rng.next_f64() < 0.7,
        HandUse::None => false,
        _ => true,
    };
    let hand = if name_hand { pick(rng, lookup(HAND_PHRASES, hands.name())) } else { "" };
    let approach =
        if long_approach && rng.next_f64() < 0.5 { pick(rng, APPROACH_PHRASES) } else { "" };
    // "opens the door of the fridge door" or "takes something out of the microwave door" read
    // badly: those templates want the bare object.
    let bare =
        template.contains("the door of") || matches!(action, Action::TakeOut | Action::PutIn);
    let obj = if bare { obj.trim_end_matches(" door") } else { obj };
    template.replace("{approach}", approach).replace("{obj}", obj).replace("{hand}", hand)
}

/// A sentence for a locomotion clip described by its gait and path shape.
pub fn locomotion_text(rng: &mut SplitMix64, gait: GaitKind, path: &str) -> String {
    let gaits: &[&str] = match gait {
        GaitKind::Walk => &["walks", "is walking", "walks casually"],
        GaitKind::Jog => &["jogs", "is jogging", "jogs lightly"],
        GaitKind::Run => &["runs", "is running", "runs quickly"],
        GaitKind::CrouchWalk => &["walks crouched", "sneaks in a crouch", "crouch-walks"],
        GaitKind::Shuffle => &["shuffles", "takes small steps"],
    };
    pick(rng, LOCOMOTION_TEMPLATES).replace("{gait}", pick(rng, gaits)).replace("{path}", path)
}
