//! Frame selections on the command line: `A:B` is the frames from A up to but not including B;
//! where a count is also meaningful, a plain `N` is a count.

use std::str::FromStr;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRange {
    pub start: u32,
    pub end: u32,
}

impl FrameRange {
    pub fn contains(&self, frame: u32) -> bool {
        (self.start..self.end).contains(&frame)
    }
}

impl FromStr for FrameRange {
    type Err = String;
    fn from_str(s: &str) -> Result<FrameRange, String> {
        let bad = || format!("expected a frame range A:B (A included, B not), found `{s}`");
        let (a, b) = s.split_once(':').ok_or_else(bad)?;
        let (start, end) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
        if end <= start {
            return Err(format!("frame range `{s}` is empty: B must be greater than A"));
        }
        Ok(FrameRange { start, end })
    }
}

/// A number of frames or a range of frame numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameCount {
    Count(usize),
    Range(FrameRange),
}

impl FromStr for FrameCount {
    type Err = String;
    fn from_str(s: &str) -> Result<FrameCount, String> {
        if s.contains(':') {
            return s.parse().map(FrameCount::Range);
        }
        s.trim()
            .parse()
            .map(FrameCount::Count)
            .map_err(|_| format!("expected a frame count N or a frame range A:B, found `{s}`"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_and_counts_parse() {
        assert_eq!("3:7".parse::<FrameRange>(), Ok(FrameRange { start: 3, end: 7 }));
        assert!("7:3".parse::<FrameRange>().is_err());
        assert!("3-7".parse::<FrameRange>().is_err());
        assert_eq!("12".parse::<FrameCount>(), Ok(FrameCount::Count(12)));
        assert_eq!("0:2".parse::<FrameCount>(), Ok(FrameCount::Range(FrameRange { start: 0, end: 2 })));
        assert!(FrameRange { start: 3, end: 7 }.contains(6) && !FrameRange { start: 3, end: 7 }.contains(7));
    }
}
