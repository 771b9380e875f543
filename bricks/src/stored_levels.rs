//! Which of a multiscale source's stored levels (OME-Zarr) become the store's pyramid levels.
//!
//! A stored level stands in for pyramid level l only when it is what pofvol's own halving
//! would make of level l − 1 (⌈d/2⌉ voxels per axis, twice the spacing; bricks/FORMAT.md,
//! "Levels"), and so does every stored level before it: the store's level dims are a rule
//! of level 0's, which readers recompute. The first stored level that breaks the rule ends
//! the run; the levels after the run are halved from the last one taken.

use crate::source::SourceLevel;

/// How the pyramid of a conversion is made.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PyramidPlan {
    /// Names of the source levels that are the store's levels 0, 1, …, in order (empty for
    /// a source without stored levels; only the finest when none could be taken).
    pub taken: Vec<String>,
    /// One line saying where the levels came from, for a source with stored levels and a
    /// store with levels beside level 0 (`None` otherwise).
    pub note: Option<String>,
}

impl PyramidPlan {
    /// Stored levels taken beside level 0.
    pub fn stored(&self) -> usize {
        self.taken.len().saturating_sub(1)
    }
}

/// The plan for a store of `n_levels` levels (level 0 included) from a source whose stored
/// levels are `stored` (finest first, the finest being the volume read).
pub fn plan(stored: &[SourceLevel], n_levels: usize) -> PyramidPlan {
    let Some(first) = stored.first() else {
        return PyramidPlan::default();
    };
    let mut taken = vec![first.name.clone()];
    let mut refusal = None;
    for pair in stored.windows(2).take(n_levels.saturating_sub(1)) {
        match pair[1].halves_of(&pair[0]) {
            Ok(()) => taken.push(pair[1].name.clone()),
            Err(why) => {
                refusal = Some(why);
                break;
            }
        }
    }
    let note = (n_levels > 1 && stored.len() > 1).then(|| {
        let k = taken.len() - 1;
        let last = &taken[k];
        let built = match (k + 1..n_levels).len() {
            0 => String::new(),
            1 => format!("level {} built by halving {last}", k + 1),
            _ => format!("levels {}..{} built by halving {last}", k + 1, n_levels - 1),
        };
        let from_source = match k {
            0 => String::new(),
            1 => format!("level 1 is the stored level {}", taken[1]),
            _ => format!(
                "levels 1..{k} are the stored levels {}",
                taken[1..].join(", ")
            ),
        };
        let why = refusal.map(|w| format!(" ({w})")).unwrap_or_default();
        match (from_source.is_empty(), built.is_empty()) {
            (false, true) => format!("pyramid: {from_source}"),
            (false, false) => format!("pyramid: {from_source}; {built}{why}"),
            _ => format!("pyramid: {built}{why}"),
        }
    });
    PyramidPlan { taken, note }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level(name: &str, dims: [u64; 3], s: f64) -> SourceLevel {
        SourceLevel {
            name: name.into(),
            dims,
            spacing: [s; 3],
            origin: [0.0; 3],
            halves: true,
        }
    }

    #[test]
    fn levels_are_taken_while_they_follow_the_rule() {
        let l = [
            level("s0", [13, 11, 9], 1.0),
            level("s1", [7, 6, 5], 2.0),
            level("s2", [3, 3, 3], 4.0), // ⌈7/2⌉ = 4: rounded down, refused
        ];
        let p = plan(&l, 4);
        assert_eq!(p.taken, ["s0", "s1"]);
        let note = p.note.unwrap();
        assert!(note.contains("level 1 is the stored level s1"), "{note}");
        assert!(note.contains("levels 2..3 built by halving s1"), "{note}");
        assert!(
            note.contains("s2 is 3x3x3, halving s1 gives 4x3x3"),
            "{note}"
        );
        // Fewer levels asked than stored: only those.
        assert_eq!(plan(&l, 1).taken, ["s0"]);
        assert_eq!(plan(&l, 1).note, None);
        assert_eq!(
            plan(&l[..2], 2).note.unwrap(),
            "pyramid: level 1 is the stored level s1"
        );
        // A level of the right size but another scale is refused.
        let l = [level("a", [8, 8, 8], 1.0), level("b", [4, 4, 4], 3.0)];
        let p = plan(&l, 3);
        assert_eq!(p.taken, ["a"]);
        assert!(p.note.unwrap().starts_with(
            "pyramid: levels 1..2 built by halving a (stored level b has spacing 3 3 3"
        ));
        assert_eq!(plan(&[], 5), PyramidPlan::default());
    }
}
