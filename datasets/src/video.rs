//! Decoding video frames with the `ffmpeg` command-line tool (Debian package `ffmpeg`):
//! frames come through a pipe as raw RGB or grey pixels, counted from 0 in stream order.

use std::collections::BTreeSet;
use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};

use anyhow::{Context, bail};

/// Whether the `ffmpeg` command can be run.
pub fn ffmpeg_available() -> bool {
    Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Width and height of a video's first video stream, from what `ffmpeg -i` prints.
pub fn video_size(path: &Path) -> anyhow::Result<(u32, u32)> {
    let output = Command::new("ffmpeg")
        .args(["-hide_banner", "-i"])
        .arg(path)
        .output()
        .context("cannot run `ffmpeg` (install the Debian package `ffmpeg`) to decode videos")?;
    let info = String::from_utf8_lossy(&output.stderr);
    for line in info.lines().filter(|l| l.contains("Video:")) {
        for token in line.split([' ', ',']) {
            let token = token.trim_end_matches(']');
            if token.starts_with("0x") {
                continue;
            }
            if let Some((w, h)) = token.split_once('x')
                && let (Ok(w), Ok(h)) = (w.parse::<u32>(), h.parse::<u32>())
                && w > 0
                && h > 0
            {
                return Ok((w, h));
            }
        }
    }
    bail!("{}: ffmpeg finds no video stream with a size in it", path.display())
}

/// Calls `each` with every frame whose index is in `wanted`, in order, as 8-bit RGB (or grey
/// with `gray`) pixels of `size`. Decoding stops after the last wanted frame; a wanted frame
/// past the end of the video is an error.
pub fn decode_frames(
    path: &Path,
    wanted: &BTreeSet<u32>,
    gray: bool,
    mut each: impl FnMut(u32, Vec<u8>) -> anyhow::Result<()>,
) -> anyhow::Result<(u32, u32)> {
    let (width, height) = video_size(path)?;
    let Some(&last) = wanted.last() else { return Ok((width, height)) };
    let channels = if gray { 1 } else { 3 };
    let mut child = Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(path)
        .args(["-vsync", "0", "-f", "rawvideo", "-pix_fmt", if gray { "gray" } else { "rgb24" }, "-"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("cannot run `ffmpeg` (install the Debian package `ffmpeg`) to decode videos")?;
    let mut stdout = child.stdout.take().expect("piped");
    let frame_bytes = width as usize * height as usize * channels;
    let mut index = 0u32;
    let result = (|| {
        loop {
            let mut buffer = vec![0u8; frame_bytes];
            match stdout.read_exact(&mut buffer) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                    bail!("{}: the video ends after {index} frames, but frame {last} is needed", path.display())
                }
                Err(e) => return Err(e).with_context(|| format!("{}: reading decoded frames", path.display())),
            }
            if wanted.contains(&index) {
                each(index, buffer)?;
            }
            if index == last {
                return Ok(());
            }
            index += 1;
        }
    })();
    // Whatever is left of the stream is not needed.
    let _ = child.kill();
    let output = child.wait_with_output();
    if result.is_err()
        && let Ok(output) = output
        && !output.stderr.is_empty()
    {
        let message = String::from_utf8_lossy(&output.stderr);
        return result.map(|()| (width, height)).with_context(|| format!("ffmpeg says: {}", message.trim()));
    }
    result.map(|()| (width, height))
}
