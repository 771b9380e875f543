//! The page `/` serves: one HTML file with its CSS and script put inline (embedded in the
//! binary: no CDN, no build step), and one range input per TF basis weight written into
//! it, so the sliders are there, in basis order, before any script runs.

use pofvol::tf::TfFamily;

const HTML: &str = include_str!("page.html");
const CSS: &str = include_str!("viewer.css");
const SCRIPT: &str = include_str!("viewer.js");

/// The page for a store titled `title` rendered with `tf` at weights `k`.
pub fn page(title: &str, tf: &TfFamily, k: &[f64]) -> String {
    let sliders: String = tf
        .bases
        .iter()
        .zip(k)
        .enumerate()
        .map(|(i, (b, &w))| {
            let name = if b.name.is_empty() {
                format!("basis {i}")
            } else {
                b.name.clone()
            };
            let max = (2.0 * w).max(4.0);
            format!(
                "<label class=weight>k{i} {}<input type=range id=k{i} data-basis={i} \
                 min=0 max={max} step=any value={w}><output id=k{i}v>{w}</output></label>\n",
                escape(&name)
            )
        })
        .collect();
    // The fixed parts first, so that no name can bring in a placeholder.
    HTML.replace("{{STYLE}}", CSS)
        .replace("{{SCRIPT}}", SCRIPT)
        .replace("{{TITLE}}", &escape(title))
        .replace("{{WEIGHTS}}", &sliders)
}

/// Text safe inside HTML elements and quoted attributes.
fn escape(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '&' => "&amp;".into(),
            '<' => "&lt;".into(),
            '>' => "&gt;".into(),
            '"' => "&quot;".into(),
            '\'' => "&#39;".into(),
            c => c.to_string(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_slider_per_basis_in_order_and_names_escaped() {
        let tf = TfFamily::parse(
            r#"{"bases": [{"name": "<b>skin</b>", "opacity": [[0, 0], [1, 0.5]]},
                          {"opacity": [[0, 0.5], [1, 0]]}], "weights": [0.5, 3]}"#,
        )
        .unwrap();
        let p = page("a&b", &tf, &tf.weights);
        assert_eq!(p.matches("type=range").count(), 2);
        let (a, b) = (p.find("id=k0 ").unwrap(), p.find("id=k1 ").unwrap());
        assert!(a < b);
        assert!(p.contains("&lt;b&gt;skin") && !p.contains("<b>skin"));
        assert!(p.contains("a&amp;b") && !p.contains("{{"));
        assert!(p.contains("value=0.5") && p.contains("value=3"));
    }
}
