//! Dims and type from a file name like `name_256x256x128_uint8.raw(.gz)`.

use crate::dtype::Dtype;

/// Parses `..._XxYxZ_TYPE.raw[.gz]`; `None` if the name does not follow that pattern.
pub fn parse_name(file_name: &str) -> Option<([u64; 3], Dtype)> {
    let lower = file_name.to_ascii_lowercase();
    let stem = lower.strip_suffix(".gz").unwrap_or(&lower);
    let stem = stem.strip_suffix(".raw").unwrap_or(stem);
    let mut parts = stem.rsplit('_');
    let dtype: Dtype = parts.next()?.parse().ok()?;
    let dims_part = parts.next()?;
    let dims: Vec<u64> = dims_part
        .split('x')
        .map(|d| d.parse::<u64>().ok())
        .collect::<Option<_>>()?;
    if dims.len() != 3 {
        return None;
    }
    Some(([dims[0], dims[1], dims[2]], dtype))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_data_folder_names() {
        assert_eq!(
            parse_name("cthead_256x256x113_uint16.raw"),
            Some(([256, 256, 113], Dtype::U16))
        );
        assert_eq!(
            parse_name("lidc_chest_256x256x133_uint8.raw.gz"),
            Some(([256, 256, 133], Dtype::U8))
        );
        assert_eq!(parse_name("x_1x2_uint8.raw"), None);
        assert_eq!(parse_name("volume.raw"), None);
        assert_eq!(parse_name("v_4x4x4_complex.raw"), None);
    }
}
