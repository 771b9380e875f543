//! Each library [`Setting`] as the flag that sets it: the library's errors and warnings name
//! the setting at fault, and the binary says it as its own flag when it prints them.

use pofvol::error::{Error, Message};
use pofvol::setting::Setting;
use pofvol_bricks::StoreSetting;

/// The flag that sets `s`.
pub fn flag(s: Setting) -> &'static str {
    match s {
        Setting::Store(s) => store_flag(s),
        Setting::Weights => "--k",
        Setting::TfRange => "--range",
        Setting::Theta => "--theta",
        Setting::Phi => "--phi",
        Setting::Fov => "--fov",
        Setting::Size => "--size",
        Setting::Zoom => "--zoom",
        Setting::Up => "--up",
        Setting::View => "--view",
        Setting::Clip => "--clip",
        Setting::Orbit => "--orbit",
        Setting::FrameRange => "--frame-range",
        Setting::Step => "--step",
        Setting::Threshold => "--threshold",
        Setting::Caster => "--caster",
        Setting::Cull => "--cull",
        Setting::PofCombine => "--pof-combine",
        Setting::Threads => "--threads",
        Setting::CacheBudget => "--cache-mb",
        Setting::Prefetch => "--prefetch",
        Setting::Supersample => "--supersample",
        Setting::ReferenceSupersample => "--reference-supersample",
        Setting::Shade => "--shade",
        Setting::Reference => "--reference",
        Setting::Classify => "--classify",
        Setting::Lod => "--lod",
        Setting::LodPixels => "--lod-pixels",
        Setting::LodTolerance => "--lod-tolerance",
        Setting::Subdiv => "--subdiv",
    }
}

/// The flag that sets the store setting `s`.
fn store_flag(s: StoreSetting) -> &'static str {
    match s {
        StoreSetting::Dims => "--dims",
        StoreSetting::Dtype => "--dtype",
        StoreSetting::TimePoint => "--t",
        StoreSetting::Channel => "--c",
        StoreSetting::Series => "--series",
        StoreSetting::Levels => "--levels",
        StoreSetting::BrickEdge => "--brick",
        StoreSetting::ZstdLevel => "--level",
    }
}

/// `m` as the binary prints it: its setting as a flag.
pub fn line(m: &Message) -> String {
    m.line(|s| flag(s).to_string())
}

/// `e` with its setting said as a flag, as text from here on (for an error that crosses
/// ranks or ends the process).
pub fn named(e: Error) -> Error {
    e.named(|s| flag(s).to_string())
}

/// Prints a scene's warnings, one line each.
pub fn print_warnings(warnings: &[Message]) {
    for w in warnings {
        eprintln!("pofvol: warning: {}", line(w));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_setting_is_said_as_its_flag() {
        let e = named(Error::setting(Setting::Step, "0 is not a positive number"));
        assert_eq!(e.to_string(), "--step: 0 is not a positive number");
        let e = named(Error::setting_value(Setting::Cull, "pof", "no POFs"));
        assert_eq!(e.to_string(), "--cull pof: no POFs");
        let e = named(
            pofvol_bricks::StoreError::setting("a.raw", StoreSetting::TimePoint, "applies to …")
                .into(),
        );
        assert_eq!(e.to_string(), "a.raw: --t applies to …");
    }
}
