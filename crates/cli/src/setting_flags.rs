//! Each library [`Setting`] as the flag that sets it, and each [`Task`] as the command that
//! does it: the library's errors and warnings name the setting at fault and the settings and
//! tasks they advise, and the binary says them in its own terms when it prints them.

use pofvol::error::{Error, Message, Vocabulary};
use pofvol::setting::Setting;
use pofvol::task::Task;
use pofvol_bricks::StoreSetting;

/// The binary's words: settings as flags, tasks as commands.
struct Flags;

impl Vocabulary for Flags {
    fn setting(&self, s: Setting) -> String {
        flag(s).to_string()
    }

    fn task(&self, t: &Task) -> String {
        command(t)
    }
}

/// The command that does `t`, in backticks as a line quotes it.
fn command(t: &Task) -> String {
    match t {
        Task::Pofs { store, tf } => {
            format!("`pofvol pof {} --tf {}`", store.display(), tf.display())
        }
        Task::PofsAgain => "`pofvol pof`".to_string(),
        Task::Levels => "`pofvol pyramid`".to_string(),
        Task::Histogram { store } => format!("`pofvol info {} --histogram`", store.display()),
    }
}

/// The flag that sets `s`.
pub fn flag(s: Setting) -> &'static str {
    match s {
        Setting::Store(s) => store_flag(s),
        Setting::Weights => "--k",
        Setting::TfRange => "--range",
        Setting::Theta => "--theta",
        Setting::Phi => "--phi",
        Setting::Fov => "--fov",
        Setting::Orthographic => "--ortho",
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
        Setting::PofSets => "--sets",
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
        StoreSetting::Apron => "--apron",
        StoreSetting::NonFinite => "--non-finite",
    }
}

/// `m` as the binary prints it: its settings as flags, its tasks as commands.
pub fn line(m: &Message) -> String {
    m.line(&Flags)
}

/// `e` with its settings said as flags and its tasks as commands, as text from here on (for
/// an error that crosses ranks or ends the process).
pub fn named(e: Error) -> Error {
    e.named(&Flags)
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

    #[test]
    fn advice_is_said_as_flags_and_commands() {
        use pofvol_bricks::Wording;
        let fix = Wording::from("give ")
            .term(Setting::Fov)
            .text(", then run ")
            .term(Task::Pofs {
                store: "ct.store".into(),
                tf: "tf.json".into(),
            });
        let m = Message::setting(Setting::Zoom, fix);
        assert_eq!(
            line(&m),
            "--zoom: give --fov, then run `pofvol pof ct.store --tf tf.json`"
        );
        // The library's own words name no flag and no command.
        assert_eq!(
            m.to_string(),
            "zoom: give field of view, then run the POF precompute of ct.store for tf.json"
        );
        let e = named(
            pofvol_bricks::StoreError::new(
                "a.raw",
                Wording::from("dims unknown: give ").term(StoreSetting::Dims),
            )
            .into(),
        );
        assert_eq!(e.to_string(), "a.raw: dims unknown: give --dims");
    }
}
