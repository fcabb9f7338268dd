//! Spatial questions answered from memory, as data and as text: what is nearest to a landmark
//! of a category, and where a category was last seen and how far it is.

use super::places::dist;
use super::{Landmark, LandmarkMemory};

/// An answer: the landmarks it is about, with a distance each, and a sentence.
#[derive(Clone, Debug, PartialEq)]
pub struct Answer {
    pub landmarks: Vec<(u64, f32)>,
    pub text: String,
}

fn most_confident<'a>(memory: &'a LandmarkMemory, category: &str) -> Option<&'a Landmark> {
    memory
        .landmarks
        .iter()
        .filter(|l| l.category == category)
        .max_by(|a, b| a.confidence.total_cmp(&b.confidence))
}

/// "What is next to the `category`?": the other landmarks by distance from the most confident
/// landmark of `category`, nearest first, at most `k`.
pub fn next_to(memory: &LandmarkMemory, category: &str, k: usize) -> Answer {
    let Some(anchor) = most_confident(memory, category) else {
        return Answer {
            landmarks: vec![],
            text: format!("I have not seen a {category}."),
        };
    };
    let mut others: Vec<(u64, f32)> = memory
        .landmarks
        .iter()
        .filter(|l| l.id != anchor.id)
        .map(|l| (l.id, dist(l.centroid, anchor.centroid)))
        .collect();
    others.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    others.truncate(k);
    let text = if others.is_empty() {
        format!("Nothing else is known near the {category}.")
    } else {
        let parts: Vec<String> = others
            .iter()
            .filter_map(|&(id, d)| {
                memory
                    .get(id)
                    .map(|l| format!("a {} ({d:.1} m)", l.category))
            })
            .collect();
        format!("Next to the {category}: {}.", parts.join(", "))
    };
    Answer {
        landmarks: others,
        text,
    }
}

/// "Where did I last see a `category`, and how far is it from `position`?"
pub fn last_seen(memory: &LandmarkMemory, category: &str, position: [f32; 3]) -> Answer {
    let latest = memory
        .landmarks
        .iter()
        .filter(|l| l.category == category)
        .max_by(|a, b| {
            a.last_seen
                .cmp(&b.last_seen)
                .then(a.confidence.total_cmp(&b.confidence))
        });
    match latest {
        None => Answer {
            landmarks: vec![],
            text: format!("I have not seen a {category}."),
        },
        Some(l) => {
            let d = dist(l.centroid, position);
            let c = l.centroid;
            Answer { landmarks: vec![(l.id, d)], text: format!("A {category} was last seen at step {} at ({:.1}, {:.1}, {:.1}), {d:.1} m away.", l.last_seen, c[0], c[1], c[2]) }
        }
    }
}

/// A question in words, answered from memory: "what is next to the plant?" (also "near",
/// "beside", "around") as [`next_to`], and "where is the chair?" or "where did I see a tv?" as
/// [`last_seen`] from `from`. The category is the longest one in memory the question names.
pub fn ask(memory: &LandmarkMemory, question: &str, from: [f32; 3]) -> Result<Answer, String> {
    let q = question.to_lowercase().replace('_', " ");
    let words: Vec<&str> = q
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .collect();
    let text = format!(" {} ", words.join(" "));
    let mut known: Vec<String> = memory
        .landmarks
        .iter()
        .map(|l| l.category.clone())
        .collect();
    known.sort();
    known.dedup();
    known.sort_by_key(|c| std::cmp::Reverse(c.len()));
    let Some(category) = known
        .iter()
        .find(|c| text.contains(&format!(" {} ", c.replace('_', " "))))
    else {
        return Err(format!(
            "{question:?} names nothing in memory; it knows: {}",
            if known.is_empty() {
                "nothing yet".into()
            } else {
                known.join(", ")
            }
        ));
    };
    let has = |w: &str| text.contains(&format!(" {w} "));
    if has("next to") || has("near") || has("beside") || has("around") || has("nearest") {
        Ok(next_to(memory, category, 5))
    } else if has("where") {
        Ok(last_seen(memory, category, from))
    } else {
        Err(format!(
            "{question:?}: ask \"what is next to the {category}?\" or \"where is the {category}?\""
        ))
    }
}
