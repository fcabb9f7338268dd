//! The feature check: a second opinion beside the detector's labels. A goal landmark's fused
//! feature is compared with the goal's text feature and with the text features of a vocabulary
//! (the categories the detector names, and always the goal's look-alikes, the categories the
//! detector confuses it with), as a CLIP check of the object's crop compares it with the
//! vocabulary's prompts. It passes when its cosine with the goal's text is high enough and no
//! other category's text is nearer. Where the nearest text is a look-alike's by a small margin,
//! the features alone cannot tell the two apart (an instance leans towards its look-alike by
//! its own amount): close views that see it as the goal decide, more of them the larger the
//! margin.

use crate::memory::same_category;
use crate::sim::CONFUSIONS;

/// The check of one feature.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    /// The cosine with the goal's text feature.
    pub similarity: f32,
    /// The category whose text is nearest, the goal's included.
    pub nearest: String,
    /// The nearest text's cosine less the goal's: 0 where the goal's is nearest.
    pub margin: f32,
}

/// What the check says of a goal landmark.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Its feature is the goal's, or close views outweigh a look-alike's nearer text.
    Goal,
    /// Nearest a look-alike's text by no more than [`LookAlikeRule::margin`]: neither the goal
    /// nor given up on, until enough close views see it as the goal.
    Undecided,
    /// Its feature is not the goal's; taken up again only by close evidence that outweighs it.
    NotGoal,
}

/// How close evidence weighs against a look-alike's nearer text.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LookAlikeRule {
    /// The least cosine with the goal's text (`AgentConfig::check_similarity`).
    pub min: f32,
    /// The largest margin at which the landmark is not given up on.
    pub margin: f32,
    /// Sides of the landmark from which close viewpoints vote for the goal (`nav/votes.rs`:
    /// from one side a detector's confusion persists) that accept a margin of 0...
    pub votes: u32,
    /// ... and one more for each this much margin (cosine).
    pub per_vote: f32,
}

impl LookAlikeRule {
    /// The close sides voting for the goal that outweigh `margin`.
    pub fn votes_for(&self, margin: f32) -> usize {
        let extra = if self.per_vote > 0.0 {
            (margin.max(0.0) / self.per_vote).ceil() as usize
        } else {
            0
        };
        self.votes as usize + extra
    }
}

/// The categories a detector reports in place of `goal`, or `goal` in place of (its
/// confusion pairs, either way round): the simulator's detector's (`sim::CONFUSIONS`). A CLIP
/// check holds them in its vocabulary whether or not the detector has named them.
pub fn look_alikes(goal: &str) -> Vec<&'static str> {
    let mut out: Vec<&'static str> = vec![];
    for &(from, to, _) in &CONFUSIONS {
        let other = if same_category(from, goal) {
            to
        } else if same_category(to, goal) {
            from
        } else {
            continue;
        };
        if !out.contains(&other) {
            out.push(other);
        }
    }
    out
}

impl Check {
    /// `feature` against the goal's text and the texts of `vocabulary` (category, text feature).
    pub fn of<'a>(
        feature: &[f32],
        goal: &str,
        goal_text: &[f32],
        vocabulary: impl IntoIterator<Item = (&'a str, &'a [f32])>,
    ) -> Self {
        let similarity = cosine(feature, goal_text);
        let mut best = (similarity, goal);
        for (category, text) in vocabulary {
            let c = cosine(feature, text);
            if c > best.0 && !same_category(category, goal) {
                best = (c, category);
            }
        }
        Self {
            similarity,
            nearest: best.1.to_string(),
            margin: best.0 - similarity,
        }
    }

    /// Whether it says the feature is the goal's: at least `min` with its text, none nearer.
    pub fn passes(&self, goal: &str, min: f32) -> bool {
        self.similarity >= min && same_category(&self.nearest, goal)
    }

    /// The verdict on a landmark of this feature seen as `goal` from `close` sides within the
    /// close range, under `rule`.
    pub fn verdict(&self, goal: &str, close: usize, rule: &LookAlikeRule) -> Verdict {
        if self.passes(goal, rule.min) {
            return Verdict::Goal;
        }
        let look_alike = look_alikes(goal)
            .iter()
            .any(|c| same_category(c, &self.nearest));
        // Nearest a look-alike, the least cosine is the look-alike's: a sofa leaning far
        // towards the chair's text can fall below it with its own, not with the pair's.
        if self.similarity + self.margin < rule.min || !look_alike {
            Verdict::NotGoal
        } else if close >= rule.votes_for(self.margin) {
            Verdict::Goal
        } else if self.margin <= rule.margin {
            Verdict::Undecided
        } else {
            Verdict::NotGoal
        }
    }
}

pub(crate) fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let d: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let n = (a.iter().map(|x| x * x).sum::<f32>() * b.iter().map(|x| x * x).sum::<f32>()).sqrt();
    if n > 0.0 {
        d / n
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_check_passes_the_goal_only_when_no_other_text_is_nearer_and_it_is_near_enough() {
        let (sofa, chair) = ([1.0, 0.0, 0.0], [0.6, 0.8, 0.0]);
        let vocabulary = [("chair", &chair[..]), ("Sofa", &sofa[..])];
        // Between the two texts, nearer the chair's: cos 0.80 with the sofa, 0.98 with the chair.
        let c = Check::of(&[0.8, 0.6, 0.0], "sofa", &sofa, vocabulary);
        assert!((c.similarity - 0.8).abs() < 1e-6 && c.nearest == "chair");
        assert!(!c.passes("sofa", 0.6));
        // Nearer the sofa's (0.99 against 0.71): passes at 0.6, not at 0.995.
        let c = Check::of(&[1.0, 0.1, 0.1], "sofa", &sofa, vocabulary);
        assert_eq!(c.nearest, "sofa");
        assert!(c.passes("SOFA", 0.6) && !c.passes("sofa", 0.995));
        // A patch of wall near no text.
        let c = Check::of(&[0.0, 0.0, 1.0], "sofa", &sofa, vocabulary);
        assert!(c.similarity == 0.0 && !c.passes("sofa", 0.6));
    }

    #[test]
    fn the_look_alikes_are_the_detectors_confusion_pairs_either_way_round() {
        assert_eq!(look_alikes("sofa"), ["chair"]);
        assert_eq!(look_alikes("TV"), ["monitor"]);
        assert_eq!(look_alikes("toilet"), ["bathtub", "sink"]);
        assert!(look_alikes("bed").is_empty());
    }

    #[test]
    fn close_views_outweigh_a_look_alikes_nearer_text_by_the_margin() {
        let rule = LookAlikeRule {
            min: 0.6,
            margin: 0.1,
            votes: 2,
            per_vote: 0.05,
        };
        let at = |deg: f32| [deg.to_radians().cos(), deg.to_radians().sin(), 0.0];
        // The sofa's text along x, the chair's at 53.13 degrees (cosine 0.6), a sofa's feature
        // at 28 degrees: cosine 0.8829 with the sofa's text, 0.9053 with the chair's.
        let (sofa, chair, table) = (at(0.0), at(53.13), [0.0, 0.0, 1.0]);
        let feature = at(28.0);
        let c = Check::of(&feature, "sofa", &sofa, [("chair", &chair[..])]);
        assert_eq!(c.nearest, "chair");
        let margin = (25.13f32.to_radians().cos() - 28f32.to_radians().cos()).abs();
        assert!((c.margin - margin).abs() < 1e-4, "{c:?}");
        // A margin of 0.022 takes the two votes and one more; until then it is looked at.
        assert_eq!(rule.votes_for(c.margin), 3);
        for (close, verdict) in [
            (0, Verdict::Undecided),
            (2, Verdict::Undecided),
            (3, Verdict::Goal),
            (9, Verdict::Goal),
        ] {
            assert_eq!(c.verdict("sofa", close, &rule), verdict, "{close}");
        }
        // Nearer a text that is no look-alike of the goal's: no votes outweigh it.
        let t = [0.0, 0.47, 0.883];
        let c = Check::of(&t, "sofa", &sofa, [("table", &table[..])]);
        assert_eq!(c.verdict("sofa", 50, &rule), Verdict::NotGoal);
        // A monitor taken for a tv: the tv's text along x, the monitor's at 60 degrees, its
        // feature at 45.57 degrees (cosine 0.7 with the tv's, 0.968 with its own): past the
        // margin at which it is looked at; only 2 + 6 close votes would outweigh 0.27.
        let (tv, monitor) = (at(0.0), at(60.0));
        let c = Check::of(&at(45.57), "tv", &tv, [("monitor", &monitor[..])]);
        assert!((c.margin - 0.268).abs() < 1e-3, "{c:?}");
        assert_eq!(c.verdict("tv", 3, &rule), Verdict::NotGoal);
        assert_eq!(c.verdict("tv", 7, &rule), Verdict::NotGoal);
        assert_eq!(c.verdict("tv", 8, &rule), Verdict::Goal);
        // Below the least cosine with its own text but above it with the look-alike's, at a
        // margin within reach: 0.57 with the tv's, 0.65 with the monitor's text.
        let f = [
            0.57,
            0.4215,
            (1.0f32 - 0.57 * 0.57 - 0.4215 * 0.4215).sqrt(),
        ];
        let c = Check::of(&f, "tv", &tv, [("monitor", &monitor[..])]);
        assert!(
            (c.similarity - 0.57).abs() < 1e-4 && (c.margin - 0.08).abs() < 1e-3,
            "{c:?}"
        );
        assert_eq!(c.verdict("tv", 3, &rule), Verdict::Undecided);
        assert_eq!(c.verdict("tv", 4, &rule), Verdict::Goal);
        // Below the least cosine with both texts (0.3 and 0.41), nothing outweighs it.
        let f = [0.3, 0.3, (1.0f32 - 0.18).sqrt()];
        let c = Check::of(&f, "tv", &tv, [("monitor", &monitor[..])]);
        assert_eq!(c.verdict("tv", 50, &rule), Verdict::NotGoal);
        // The goal's own text nearest: the goal, votes or none.
        let c = Check::of(&at(10.0), "tv", &tv, [("monitor", &monitor[..])]);
        assert_eq!((c.margin, c.verdict("tv", 0, &rule)), (0.0, Verdict::Goal));
    }
}
