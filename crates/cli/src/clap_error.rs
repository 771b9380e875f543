//! clap's usage errors in one line that keeps their point: the fault with the names it
//! lists (a missing argument's, an invalid value's), clap's suggestion ("a similar
//! subcommand exists: 'render'"), and where to read more. clap's own text spreads this over
//! up to eight lines with blank ones and a usage line.

/// The line to print (without the `pofvol: ` prefix).
pub fn brief(text: &str) -> String {
    let mut lines = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"));
    let head = lines
        .next()
        .unwrap_or("invalid arguments")
        .trim_start_matches("error: ")
        .to_string();
    let (tips, names): (Vec<&str>, Vec<&str>) = lines.partition(|l| l.starts_with("tip:"));
    let head = if names.is_empty() {
        head
    } else {
        format!("{} {}", head, names.join(", "))
    };
    let mut out = head;
    // One tip is enough; several are rare and repeat the idea.
    if let Some(t) = tips.first() {
        out = format!("{out}; {t}");
    }
    let help = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("Usage: "))
        .map(|u| {
            // "pofvol render [OPTIONS] ..." → "pofvol render --help".
            let cmd: Vec<&str> = u
                .split_whitespace()
                .take_while(|w| !w.starts_with(['[', '<', '-']))
                .collect();
            format!("see `{} --help`", cmd.join(" "))
        })
        .unwrap_or_else(|| "see --help".into());
    format!("{out} ({help})")
}

#[cfg(test)]
mod tests {
    use super::brief;

    #[test]
    fn keeps_the_missing_argument_and_the_tip() {
        let missing = "error: the following required arguments were not provided:\n  --tf <TF>\n  --output <OUTPUT>\n\nUsage: pofvol render --tf <TF> --output <OUTPUT> <STORE>\n\nFor more information, try '--help'.\n";
        assert_eq!(
            brief(missing),
            "the following required arguments were not provided: --tf <TF>, --output <OUTPUT> \
             (see `pofvol render --help`)"
        );
        let typo = "error: unrecognized subcommand 'rendr'\n\n  tip: a similar subcommand exists: 'render'\n\nUsage: pofvol <COMMAND>\n\nFor more information, try '--help'.\n";
        assert_eq!(
            brief(typo),
            "unrecognized subcommand 'rendr'; tip: a similar subcommand exists: 'render' \
             (see `pofvol --help`)"
        );
    }
}
