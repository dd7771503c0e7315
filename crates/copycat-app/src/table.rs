//! Rows for people's tools: CSV fields quoted as RFC 4180 says, and the names of tracking
//! states as the record and estimate outputs spell them.

use estimator::TrackingState;

/// One CSV field: as it is, or in double quotes (inner quotes doubled) when it holds a
/// comma, a quote, a carriage return or a line feed.
pub fn csv_field(s: &str) -> std::borrow::Cow<'_, str> {
    if s.contains([',', '"', '\r', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\"")).into()
    } else {
        s.into()
    }
}

/// A tracking state in one lower-case word (`acquired`, `tracking`, `reacquired`,
/// `no_hand`, `no_match`).
pub fn state_name(s: TrackingState) -> &'static str {
    match s {
        TrackingState::Acquired => "acquired",
        TrackingState::Tracking => "tracking",
        TrackingState::Reacquired => "reacquired",
        TrackingState::NoHand => "no_hand",
        TrackingState::NoMatch => "no_match",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_quoted_only_when_needed() {
        assert_eq!(csv_field("a/b.png"), "a/b.png");
        assert_eq!(csv_field("a,b.png"), "\"a,b.png\"");
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
        assert_eq!(csv_field("two\nlines"), "\"two\nlines\"");
    }
}
