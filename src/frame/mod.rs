//! What the frame's stages share: the settings of a frame, the bricks placed on screen and
//! the frame context (camera, pixel rays, the frame's table, shading) that every stage after
//! placement reads. The stages, in order: order (`order`) → cull (`cull`) → page in
//! (`render::paging`) → cast (`raycast`, per screen tile in `render::tiles`) → composite
//! (`render::tiles`). Each stage takes a `FrameContext` and imports nothing above it.
//!
//! One concept a file: the culling mode (`cull_mode.rs`) and what it does with the POFs
//! (`pof_use.rs`), the caster (`caster_kind.rs`), the settings with every frame default and
//! their check (`settings.rs`), the placed brick (`placed_brick.rs`), the stages' shared
//! context (`context.rs`) and the classified levels as a frame draws them (`class_frame.rs`).

mod caster_kind;
mod class_frame;
mod context;
mod cull_mode;
mod placed_brick;
mod pof_use;
mod settings;

pub use caster_kind::CasterKind;
pub(crate) use class_frame::ClassFrame;
pub(crate) use context::FrameContext;
pub use cull_mode::CullMode;
pub(crate) use placed_brick::PlacedBrick;
pub use pof_use::PofUse;
pub use settings::{
    FrameSettings, DEFAULT_JITTER, DEFAULT_PREFETCH, DEFAULT_STEP, DEFAULT_THRESHOLD, MAX_STEP,
    MIN_STEP, REFERENCE_STEP,
};
