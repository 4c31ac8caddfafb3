//! The keys the viewer knows, by the names scripts and the help overlay use, and what each
//! does. The window maps its platform keys to these; everything after that is the same for a
//! person and a script.

/// A key the viewer responds to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Key {
    /// Fly forward.
    W,
    /// Strafe left.
    A,
    /// Fly back.
    S,
    /// Strafe right.
    D,
    /// Down.
    Q,
    /// Up.
    E,
    /// Up (as E).
    Space,
    /// Down (as Q).
    Ctrl,
    /// Fast while held.
    Shift,
    /// Traversal method 1..7 (naive, coherence, quadtree, raster, hybrid, oracle, reference).
    Digit(u8),
    /// Finer bounding level.
    Plus,
    /// Coarser bounding level.
    Minus,
    /// Level chosen automatically.
    L,
    /// Next render profile.
    P,
    /// Orbit the point under the cursor / back to flight.
    O,
    /// Terrain following on and off.
    T,
    /// Effect toggles by their help-overlay key.
    F(u8),
    /// Supersampling 1, 2, 3 ... 1.
    X,
    /// GPU variant (two-pass / single-pass).
    G,
    /// Distance source (GPU module / cpu).
    C,
    /// The statistics overlay on and off.
    Tab,
    /// Back to the scene's camera.
    Home,
    /// Close.
    Escape,
}

impl Key {
    /// The key's name in scripts and the help overlay.
    pub fn name(self) -> String {
        match self {
            Key::Digit(n) => n.to_string(),
            Key::F(n) => format!("F{n}"),
            other => format!("{other:?}"),
        }
    }
}

impl std::str::FromStr for Key {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let named = [
            ("W", Key::W),
            ("A", Key::A),
            ("S", Key::S),
            ("D", Key::D),
            ("Q", Key::Q),
            ("E", Key::E),
            ("Space", Key::Space),
            ("Ctrl", Key::Ctrl),
            ("Shift", Key::Shift),
            ("Plus", Key::Plus),
            ("Minus", Key::Minus),
            ("L", Key::L),
            ("P", Key::P),
            ("O", Key::O),
            ("T", Key::T),
            ("X", Key::X),
            ("G", Key::G),
            ("C", Key::C),
            ("Tab", Key::Tab),
            ("Home", Key::Home),
            ("Escape", Key::Escape),
        ];
        if let Some((_, k)) = named.iter().find(|(n, _)| n.eq_ignore_ascii_case(s)) {
            return Ok(*k);
        }
        if let Ok(n @ 1..=7) = s.parse::<u8>() {
            return Ok(Key::Digit(n));
        }
        if let Some(n) = s
            .strip_prefix(['F', 'f'])
            .and_then(|n| n.parse::<u8>().ok())
            .filter(|n| (1..=12).contains(n))
        {
            return Ok(Key::F(n));
        }
        Err(format!(
            "unknown key '{s}' (W A S D Q E Space Ctrl Shift 1-7 Plus Minus L P O T X G C Tab Home Escape F1-F12)"
        ))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::Key;

    #[test]
    fn names_round_trip() {
        for k in [
            Key::W,
            Key::Space,
            Key::Digit(3),
            Key::F(12),
            Key::Plus,
            Key::Home,
        ] {
            assert_eq!(k.name().parse::<Key>().unwrap(), k);
        }
        assert_eq!("f1".parse::<Key>().unwrap(), Key::F(1));
        assert!("8".parse::<Key>().is_err());
        assert!("F13".parse::<Key>().is_err());
        assert!("Banana".parse::<Key>().unwrap_err().contains("unknown key"));
    }
}
