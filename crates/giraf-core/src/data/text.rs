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
            "someone swings {obj} open{hand}",
            "the person reaches for the handle and opens {obj}{hand}",
            "a person walks to {obj} and pulls it open{hand}",
            "go over and open {obj}{hand}",
            "someone yanks {obj} open{hand}",
            "open up {obj}{hand}",
            "pull {obj} open{hand}",
        ],
    ),
    (
        "close",
        &[
            "a person {approach}closes {obj}{hand}",
            "a person closing {obj}{hand}",
            "someone {approach}shuts {obj}{hand}",
            "the person pushes {obj} closed{hand}",
            "someone swings {obj} shut{hand}",
            "the person shuts {obj} that was left open{hand}",
            "a person walks to {obj} and pushes it shut{hand}",
            "go over and close {obj}{hand}",
            "give {obj} a push until it shuts{hand}",
            "close up {obj}{hand}",
        ],
    ),
    (
        "open_close",
        &[
            "a person {approach}opens {obj} and closes it again{hand}",
            "a person opening and closing {obj}{hand}",
            "someone opens {obj}, waits a moment and shuts it{hand}",
            "a person opens {obj}, then closes it{hand}",
            "someone pulls {obj} open and pushes it shut again{hand}",
            "the person opens {obj} for a moment and then shuts it{hand}",
            "open {obj} briefly, then close it{hand}",
            "quickly open {obj} and close it{hand}",
            "open {obj} up and then shut it{hand}",
            "go and open {obj}, then close it once more{hand}",
        ],
    ),
    (
        "take_out",
        &[
            "a person {approach}opens {obj}, takes something out and closes it{hand}",
            "a person taking something out of {obj}{hand}",
            "someone gets something from {obj}{hand}",
            "a person fetches an item from {obj}{hand}",
            "someone opens {obj}, grabs something and closes it again{hand}",
            "grab something out of {obj}{hand}",
            "take an item out of {obj}{hand}",
        ],
    ),
    (
        "put_in",
        &[
            "a person {approach}opens {obj}, puts something in and closes it{hand}",
            "a person putting something into {obj}{hand}",
            "someone places an item in {obj}{hand}",
            "a person stores an item in {obj}{hand}",
            "someone opens {obj}, puts an item inside and shuts it{hand}",
            "put an item into {obj}{hand}",
            "store something in {obj}{hand}",
        ],
    ),
];

/// Take-out and put-in sentences that name the thing moved (`{item}`, from [`ITEMS`]). People
/// say "get the milk out of the fridge", not "take something out"; with only the generic
/// templates the intent head read "get a drink out of the fridge" as a walk (locomotion 0.51)
/// while "take something out of the fridge" read as a take-out (0.98).
pub const ITEM_TEMPLATES: &[(&str, &[&str])] = &[
    (
        "take_out",
        &[
            "get {item} out of {obj}{hand}",
            "a person takes {item} out of {obj}{hand}",
            "someone opens {obj} and takes out {item}{hand}",
            "grab {item} from {obj}{hand}",
            "fetch {item} from {obj} and close it again{hand}",
        ],
    ),
    (
        "put_in",
        &[
            "put {item} away in {obj}{hand}",
            "a person puts {item} into {obj}{hand}",
            "someone opens {obj}, puts {item} inside and closes it{hand}",
            "place {item} in {obj}{hand}",
            "store {item} in {obj} and shut it{hand}",
        ],
    ),
];

/// What a person takes out of or puts into each object category. The hard set's own items ("a
/// drink", "your food", "something") are not here, so its prompts stay sentences the model
/// never trained on (giraf's `eval::hard_set` test `no_hard_set_prompt_is_a_training_sentence`).
pub const ITEMS: &[(&str, &[&str])] = &[
    (
        "refrigerator",
        &["the milk", "a bottle of water", "the butter", "some juice", "a carton of eggs"],
    ),
    ("microwave", &["the plate", "a bowl of soup", "the leftovers", "a mug of tea"]),
    ("drawer", &["a spoon", "the scissors", "the keys", "a pen"]),
    ("washing_machine", &["the laundry", "a towel", "the wet clothes"]),
    ("closet", &["a coat", "a jacket", "the umbrella"]),
];

/// Share of take-outs and put-ins whose sentence names the item.
pub const ITEM_SHARE: f64 = 0.5;

/// Hand phrases.
pub const HAND_PHRASES: &[(&str, &[&str])] = &[
    (
        "left",
        &[" with the left hand", " using the left hand", " with their left hand", " with the left"],
    ),
    (
        "right",
        &[
            " with the right hand",
            " using the right hand",
            " with their right hand",
            " with the right",
        ],
    ),
    ("both", &[" with both hands", " using both hands", " with two hands"]),
];

/// Approach phrases (used when the walk to the object is long).
pub const APPROACH_PHRASES: &[&str] = &[
    "walks over and ",
    "walks up and ",
    "goes over and ",
    "approaches and ",
    "crosses the room and ",
    "steps up and ",
];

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
    let items = lookup(ITEMS, category);
    let with_item = matches!(action, Action::TakeOut | Action::PutIn)
        && !items.is_empty()
        && rng.next_f64() < ITEM_SHARE;
    let template = if with_item {
        pick(rng, lookup(ITEM_TEMPLATES, action.name()))
    } else {
        pick(rng, lookup(TEMPLATES, action.name()))
    };
    let item = if with_item { pick(rng, items) } else { "" };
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
    template
        .replace("{approach}", approach)
        .replace("{obj}", obj)
        .replace("{hand}", hand)
        .replace("{item}", item)
}

/// Templates of locomotion with an object in the scene that the person does not touch, by
/// kind; `{obj}` is an object phrase, `{gait}` a gait verb ("walks", "jogs", …) and `{go}` its
/// imperative ("walk", "jog", …) where the kind has one; the imperatives are there because
/// people type commands, and an intent head that saw "stops" only in the third person read
/// "… and stop" as a closing (docs/training.md, stage 14). The object is named so the network learns that text, not the object's presence,
/// decides whether it is touched.
pub const SCENE_LOCOMOTION_TEMPLATES: &[(&str, &[&str])] = &[
    (
        "stop",
        &[
            "a person {gait} up to {obj} and stops",
            "someone {gait} over to {obj} and stands in front of it",
            "the person {gait} towards {obj} and comes to a halt in front of it",
            "a person {gait} to {obj} and waits there",
            "a person approaches {obj} and stops without touching it",
            "someone {gait} up to {obj}, stops and looks at it",
            "a person {gait} over to {obj} and stays there",
            "{go} up to {obj} and stop there",
            "{go} over to {obj} and stay put",
            "make your way to {obj} and stand still",
            "{go} towards {obj} and come to a stop",
        ],
    ),
    (
        "past",
        &[
            "a person {gait} past {obj}",
            "someone {gait} by {obj} without stopping",
            "the person {gait} along in front of {obj} and keeps going",
            "a person passes {obj} on the way to the other side",
            "someone {gait} past {obj} without touching it",
            "{go} right past {obj}",
            "{go} along {obj} and keep going",
        ],
    ),
    (
        "turn_away",
        &[
            "a person turns away from {obj}",
            "someone standing at {obj} turns around and faces away from it",
            "the person turns their back on {obj}",
            "a person turns away from {obj} and walks off",
            "someone turns around and leaves {obj} behind",
            "turn around and face away from {obj}",
            "turn away from {obj} and leave it be",
        ],
    ),
    (
        "back_up",
        &[
            "a person steps back from {obj}",
            "someone backs away from {obj}",
            "the person takes a few steps backwards away from {obj}",
            "a person moves back from {obj} while facing it",
            "step backwards away from {obj}",
            "move away from {obj} backwards",
        ],
    ),
    (
        "side_step",
        &[
            "a person steps sideways in front of {obj}",
            "someone side-steps along {obj}",
            "the person shuffles to the side in front of {obj}",
            "step to the side in front of {obj}",
        ],
    ),
    (
        "stand",
        &[
            "a person stands in front of {obj}",
            "someone waits by {obj}",
            "the person stands still next to {obj} and does nothing",
            "a person stands at {obj} without opening it",
            "stand in front of {obj} and do nothing",
            "just wait next to {obj}",
        ],
    ),
];

/// The gait verb of a scene locomotion sentence (third person).
fn gait_verb(rng: &mut SplitMix64, gait: GaitKind) -> &'static str {
    let verbs: &[&str] = match gait {
        GaitKind::Walk => &["walks", "walks", "strolls", "goes"],
        GaitKind::Jog => &["jogs", "runs"],
        GaitKind::Run => &["runs"],
        GaitKind::CrouchWalk => &["sneaks crouched", "crouch-walks"],
        GaitKind::Shuffle => &["shuffles", "steps"],
    };
    pick(rng, verbs)
}

/// The gait verb of an imperative scene locomotion sentence.
fn gait_imperative(rng: &mut SplitMix64, gait: GaitKind) -> &'static str {
    let verbs: &[&str] = match gait {
        GaitKind::Walk => &["walk", "walk", "stroll", "go"],
        GaitKind::Jog => &["jog", "run"],
        GaitKind::Run => &["run"],
        GaitKind::CrouchWalk => &["sneak crouched", "crouch-walk"],
        GaitKind::Shuffle => &["shuffle", "step"],
    };
    pick(rng, verbs)
}

/// A sentence for locomotion of `kind` (a key of [`SCENE_LOCOMOTION_TEMPLATES`]) with the
/// object `category` in the scene, untouched.
pub fn scene_locomotion_text(
    rng: &mut SplitMix64,
    kind: &str,
    gait: GaitKind,
    category: &str,
) -> String {
    let template = pick(rng, lookup(SCENE_LOCOMOTION_TEMPLATES, kind));
    let objs = ObjectCategory::from_name(category).map(|c| c.info().phrases).unwrap_or(&[]);
    let obj_owned = format!("the {}", category.replace('_', " "));
    // "stands in front of the fridge door" reads oddly: the bare object here.
    let obj = if objs.is_empty() { obj_owned.as_str() } else { pick(rng, objs) };
    let obj = obj.trim_end_matches(" door");
    let go = gait_imperative(rng, gait);
    let gait = gait_verb(rng, gait);
    template.replace("{obj}", obj).replace("{gait}", gait).replace("{go}", go)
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

#[cfg(any(test, feature = "test-support"))]
/// Every sentence the interaction and scene-locomotion templates can write (hand and
/// approach phrases included; the "bare object" trimming applied both ways). For tests: the
/// hard set (giraf's `eval::hard_set`) must contain none of them.
pub fn every_sentence() -> std::collections::HashSet<String> {
    let mut out = std::collections::HashSet::new();
    let objects: Vec<String> = crate::object::CATEGORIES
        .iter()
        .flat_map(|c| {
            c.phrases.iter().flat_map(|p| [p.to_string(), p.trim_end_matches(" door").to_string()])
        })
        .collect();
    let hands: Vec<&str> = std::iter::once("")
        .chain(HAND_PHRASES.iter().flat_map(|(_, v)| v.iter().copied()))
        .collect();
    let approaches: Vec<&str> =
        std::iter::once("").chain(APPROACH_PHRASES.iter().copied()).collect();
    for (_, templates) in TEMPLATES {
        for t in *templates {
            for o in &objects {
                for h in &hands {
                    for a in &approaches {
                        out.insert(
                            t.replace("{approach}", a).replace("{obj}", o).replace("{hand}", h),
                        );
                    }
                }
            }
        }
    }
    let items: Vec<&str> = ITEMS.iter().flat_map(|(_, v)| v.iter().copied()).collect();
    for (_, templates) in ITEM_TEMPLATES {
        for t in *templates {
            for o in &objects {
                for h in &hands {
                    for i in &items {
                        out.insert(t.replace("{obj}", o).replace("{hand}", h).replace("{item}", i));
                    }
                }
            }
        }
    }
    let gaits = [
        "walks",
        "strolls",
        "goes",
        "jogs",
        "runs",
        "sneaks crouched",
        "crouch-walks",
        "shuffles",
        "steps",
    ];
    let imperatives =
        ["walk", "stroll", "go", "jog", "run", "sneak crouched", "crouch-walk", "shuffle", "step"];
    for (_, templates) in SCENE_LOCOMOTION_TEMPLATES {
        for t in *templates {
            for o in &objects {
                for g in gaits {
                    for go in imperatives {
                        out.insert(t.replace("{obj}", o).replace("{gait}", g).replace("{go}", go));
                    }
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Take-outs and put-ins name their item about `ITEM_SHARE` of the time, an item of the
    /// object's own category, with every slot filled; other actions never do.
    #[test]
    fn take_outs_name_an_item_of_their_object() {
        let mut rng = SplitMix64::new(11);
        let fridge_items = lookup(ITEMS, "refrigerator");
        let n = 400;
        let named = (0..n)
            .filter(|_| {
                let t = interaction_text(
                    &mut rng,
                    Action::TakeOut,
                    "refrigerator",
                    HandUse::Right,
                    false,
                );
                assert!(!t.contains('{'), "{t}");
                fridge_items.iter().any(|i| t.contains(i))
            })
            .count();
        assert!((named as f64 / n as f64 - ITEM_SHARE).abs() < 0.08, "{named} of {n}");
        for _ in 0..100 {
            let t = interaction_text(&mut rng, Action::Open, "microwave", HandUse::Left, true);
            assert!(!lookup(ITEMS, "microwave").iter().any(|i| t.contains(i)), "{t}");
        }
        for (cat, _) in ITEMS {
            assert!(crate::object::ObjectCategory::from_name(cat).is_ok(), "{cat}");
        }
    }

    #[test]
    fn scene_locomotion_text_names_the_object_and_fills_every_slot() {
        let mut rng = SplitMix64::new(4);
        for (kind, _) in SCENE_LOCOMOTION_TEMPLATES {
            for _ in 0..20 {
                let t = scene_locomotion_text(&mut rng, kind, GaitKind::Walk, "refrigerator");
                assert!(
                    !t.contains('{')
                        && (t.contains("fridge")
                            || t.contains("refrigerator")
                            || t.contains("icebox")),
                    "{t}"
                );
            }
        }
    }
}
