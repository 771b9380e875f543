//! The command line's enumerations, as clap `ValueEnum`s with the contract's spellings, and
//! what each becomes in the library (whose types carry no clap derive: clap is not part of
//! its public API).

use clap::ValueEnum;
use pofvol::frame::{CasterKind, CullMode};
use pofvol::orientation::NamedView;
use pofvol::pof::{Combine, Encoding};
use pofvol::tf::Classify;
use pofvol_bricks::{Curve, Dtype, NonFinite};

/// `--cull`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CullArg {
    /// Render every non-empty brick.
    None,
    /// Cull with the precomputed POFs alone (the paper's culling).
    Pof,
    /// The real image so far plus POF bounds where POFs exist (default).
    Feedback,
    /// The sequential oracle: cull on the real composited image.
    Exact,
}

impl From<CullArg> for CullMode {
    fn from(c: CullArg) -> CullMode {
        match c {
            CullArg::None => CullMode::None,
            CullArg::Pof => CullMode::Pof,
            CullArg::Feedback => CullMode::Feedback,
            CullArg::Exact => CullMode::Exact,
        }
    }
}

/// `--caster`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CasterArg {
    /// Explicit SIMD at the widest width built (16 AVX-512 lanes, else 8).
    Simd,
    /// Explicit SIMD in 8 lanes (every build). [pofvol]
    Simd8,
    /// Explicit SIMD in 16 AVX-512 lanes (AVX-512 builds). [pofvol]
    Simd16,
    /// One ray at a time (the conformance reference).
    Scalar,
}

impl From<CasterArg> for CasterKind {
    fn from(c: CasterArg) -> CasterKind {
        match c {
            CasterArg::Simd => CasterKind::Simd,
            CasterArg::Simd8 => CasterKind::Simd8,
            CasterArg::Simd16 => CasterKind::Simd16,
            CasterArg::Scalar => CasterKind::Scalar,
        }
    }
}

/// `--curve`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CurveArg {
    /// Hilbert curve.
    Hilbert,
    /// Z-order (Morton).
    #[value(alias = "morton")]
    Z,
}

impl From<CurveArg> for Curve {
    fn from(c: CurveArg) -> Curve {
        match c {
            CurveArg::Hilbert => Curve::Hilbert,
            CurveArg::Z => Curve::Z,
        }
    }
}

/// `--encoding`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum EncodingArg {
    /// Exact minima per view.
    Table,
    /// Cubic in θ, φ, shifted down to stay conservative.
    Poly,
}

impl From<EncodingArg> for Encoding {
    fn from(e: EncodingArg) -> Encoding {
        match e {
            EncodingArg::Table => Encoding::Table,
            EncodingArg::Poly => Encoding::Poly,
        }
    }
}

/// `--pof-combine`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CombineArg {
    /// Σ kᵢ·min Dᵢ, conservative.
    Bound,
    /// The paper's POF sets, aggressive.
    Sets,
}

impl From<CombineArg> for Combine {
    fn from(c: CombineArg) -> Combine {
        match c {
            CombineArg::Bound => Combine::Bound,
            CombineArg::Sets => Combine::Sets,
        }
    }
}

/// `--dtype` (case-insensitive; the long names of file names are aliases).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DtypeArg {
    /// Unsigned 8-bit.
    #[value(alias = "uint8", alias = "uchar")]
    U8,
    /// Unsigned 16-bit.
    #[value(alias = "uint16", alias = "ushort")]
    U16,
    /// Signed 16-bit.
    #[value(alias = "int16", alias = "short")]
    I16,
    /// 32-bit float.
    #[value(alias = "float32", alias = "float")]
    F32,
}

impl From<DtypeArg> for Dtype {
    fn from(d: DtypeArg) -> Dtype {
        match d {
            DtypeArg::U8 => Dtype::U8,
            DtypeArg::U16 => Dtype::U16,
            DtypeArg::I16 => Dtype::I16,
            DtypeArg::F32 => Dtype::F32,
        }
    }
}

/// `--non-finite`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum NonFiniteArg {
    /// Refuse the volume.
    Reject,
    /// NaN → 0, ±inf → ±max.
    Zero,
}

impl From<NonFiniteArg> for NonFinite {
    fn from(n: NonFiniteArg) -> NonFinite {
        match n {
            NonFiniteArg::Reject => NonFinite::Reject,
            NonFiniteArg::Zero => NonFinite::Zero,
        }
    }
}

/// `--classify`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ClassifyArg {
    /// Per frame: pre where a weighted basis has an opacity peak narrower than a quarter of
    /// the value change of one step, else post.
    Auto,
    /// Each sample looked up in the frame's table.
    Post,
    /// The segment between consecutive samples pre-integrated.
    Pre,
    /// Pre-integrated, colour with self-attenuation (f64 reference only). [pofvol]
    PreAttenuated,
}

impl From<ClassifyArg> for Classify {
    fn from(c: ClassifyArg) -> Classify {
        match c {
            ClassifyArg::Auto => Classify::Auto,
            ClassifyArg::Post => Classify::Post,
            ClassifyArg::Pre => Classify::Pre,
            ClassifyArg::PreAttenuated => Classify::PreAttenuated,
        }
    }
}

/// `--view`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ViewArg {
    /// From the front, head up.
    Anterior,
    /// From the back, head up.
    Posterior,
    /// From the patient's left, head up.
    Left,
    /// From the patient's right, head up.
    Right,
    /// From above the head, face up.
    Superior,
    /// From below the feet, face up.
    Inferior,
}

impl From<ViewArg> for NamedView {
    fn from(v: ViewArg) -> NamedView {
        match v {
            ViewArg::Anterior => NamedView::Anterior,
            ViewArg::Posterior => NamedView::Posterior,
            ViewArg::Left => NamedView::Left,
            ViewArg::Right => NamedView::Right,
            ViewArg::Superior => NamedView::Superior,
            ViewArg::Inferior => NamedView::Inferior,
        }
    }
}
