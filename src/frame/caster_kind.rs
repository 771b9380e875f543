//! Which caster samples a frame's bricks, and which of them this CPU runs.

/// Which caster samples the bricks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CasterKind {
    /// Explicit SIMD at the widest width the CPU runs: [`CasterKind::Simd16`] where it has
    /// AVX-512F, else [`CasterKind::Simd8`] (default).
    Simd,
    /// Explicit SIMD, 8 `wide` lanes (every build).
    Simd8,
    /// Explicit SIMD, 16 AVX-512 lanes (CPUs with AVX-512F only, detected at run time;
    /// elsewhere a frame refuses it).
    Simd16,
    /// One ray at a time (the conformance reference for the SIMD caster).
    Scalar,
}

impl CasterKind {
    /// The `--caster` spelling (the stats' `caster`).
    pub const fn name(self) -> &'static str {
        match self {
            CasterKind::Simd => "simd",
            CasterKind::Simd8 => "simd8",
            CasterKind::Simd16 => "simd16",
            CasterKind::Scalar => "scalar",
        }
    }

    /// Whether this CPU runs the caster. Every build compiles every width; only `Simd16`
    /// may not run, since it needs AVX-512F (detected at run time).
    pub fn runs_here(self) -> bool {
        match self {
            CasterKind::Simd16 => crate::simd::has_avx512(),
            _ => true,
        }
    }

    /// The SIMD widths this CPU runs, narrowest first: what conformance tests cover.
    pub fn simd_widths() -> Vec<CasterKind> {
        [CasterKind::Simd8, CasterKind::Simd16]
            .into_iter()
            .filter(|c| c.runs_here())
            .collect()
    }

    /// `Simd` resolved to the width it runs at; other kinds unchanged.
    pub fn resolved(self) -> CasterKind {
        match self {
            CasterKind::Simd if CasterKind::Simd16.runs_here() => CasterKind::Simd16,
            CasterKind::Simd => CasterKind::Simd8,
            other => other,
        }
    }
}
