//! The viewer's access token: 128 random bits from the kernel, in the printed URL (as
//! Jupyter does). Every HTTP request and the WebSocket upgrade must carry it as
//! `?token=…`: none is 401, a wrong one 403.

use pofvol::error::{Error, Result};
use std::io::Read;

/// A secret the URL carries.
pub struct Token(String);

/// Whether a request may pass.
#[derive(Debug, PartialEq, Eq)]
pub enum Access {
    /// The right token.
    Granted,
    /// No token: 401.
    Missing,
    /// Another token: 403.
    Wrong,
}

impl Token {
    /// 16 bytes of `/dev/urandom`, as 32 hex digits.
    pub fn random() -> Result<Token> {
        let mut b = [0u8; 16];
        std::fs::File::open("/dev/urandom")
            .and_then(|mut f| f.read_exact(&mut b))
            .map_err(|e| Error::new("/dev/urandom", format!("cannot read: {e}")))?;
        Ok(Token(b.iter().map(|x| format!("{x:02x}")).collect()))
    }

    /// The token's text.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Whether the request target (`/path?query`) carries this token.
    pub fn check(&self, target: &str) -> Access {
        let query = target.split_once('?').map_or("", |(_, q)| q);
        let given = query.split('&').find_map(|kv| kv.strip_prefix("token="));
        match given {
            None => Access::Missing,
            Some(t) if same(t.as_bytes(), self.0.as_bytes()) => Access::Granted,
            Some(_) => Access::Wrong,
        }
    }
}

/// Compares in time independent of where the strings differ (no timing oracle).
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_right_token_passes() {
        let t = Token::random().unwrap();
        assert_eq!(t.as_str().len(), 32);
        assert_ne!(t.as_str(), Token::random().unwrap().as_str());
        let good = format!("/ws?token={}", t.as_str());
        assert_eq!(t.check(&good), Access::Granted);
        assert_eq!(
            t.check(&format!("/?a=1&token={}", t.as_str())),
            Access::Granted
        );
        assert_eq!(t.check("/"), Access::Missing);
        assert_eq!(t.check("/?tok=1"), Access::Missing);
        assert_eq!(t.check("/?token="), Access::Wrong);
        assert_eq!(t.check(&good[..good.len() - 1]), Access::Wrong);
        assert_eq!(t.check(&format!("{good}0")), Access::Wrong);
    }
}
