//! The web viewer (viewer/index.html, three.js from npm) in headless Chromium: it loads a GLB of
//! a trained CesiumMan run without errors, reports its vertices, joints and correctives, paints a
//! joint's weights, and draws the character over a plausible part of the frame. Chromium is
//! `$VINECS_CHROMIUM` or `chromium` (Debian's package, installed by scripts/test.sh).

mod common;

use std::net::TcpListener;
use std::path::Path;
use std::process::{Child, Command, Stdio};

use common::trained_run;

struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn chromium(args: &[&str], url: &str) -> std::process::Output {
    let program = std::env::var("VINECS_CHROMIUM").unwrap_or_else(|_| "chromium".to_string());
    Command::new(&program)
        .args(["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"])
        .args(["--window-size=800,600", "--virtual-time-budget=15000", "--hide-scrollbars"])
        .args(args)
        .arg(url)
        .output()
        .unwrap_or_else(|e| panic!("{program} does not run ({e}); scripts/test.sh installs Debian's chromium"))
}

fn element<'a>(dom: &'a str, id: &str) -> &'a str {
    let start = dom.find(&format!("id=\"{id}\">")).unwrap_or_else(|| panic!("no #{id} in the page:\n{dom}"));
    let rest = &dom[start + id.len() + 6..];
    &rest[..rest.find("</div>").unwrap()]
}

#[test]
fn the_viewer_shows_the_exported_character() {
    let dir = tempfile::tempdir().unwrap();
    let (capture, run) = trained_run(&dir.path().join("run"), [20, 5, 0]);
    // The served directory: the viewer's files and its node_modules, and the GLB.
    let viewer = Path::new(env!("CARGO_MANIFEST_DIR")).join("../viewer");
    assert!(
        viewer.join("node_modules/three").is_dir(),
        "viewer/node_modules is missing: run `npm ci --prefix viewer` (scripts/test.sh does)"
    );
    let site = dir.path().join("site");
    std::fs::create_dir_all(site.join("data")).unwrap();
    for name in ["index.html", "main.js", "node_modules"] {
        std::os::unix::fs::symlink(viewer.join(name).canonicalize().unwrap(), site.join(name)).unwrap();
    }
    vinecs_export::export_gltf(&run, &capture, None, 8, &site.join("data/character.glb")).unwrap();
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let _server = Server(
        Command::new("python3")
            .args(["-m", "http.server", &port.to_string(), "--bind", "127.0.0.1", "--directory"])
            .arg(&site)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let base = format!("http://127.0.0.1:{port}/index.html?file=data/character.glb");
    let mut dom = String::new();
    for _ in 0..20 {
        let output = chromium(&["--dump-dom"], &base);
        dom = String::from_utf8_lossy(&output.stdout).to_string();
        if dom.contains("data-loaded") || dom.contains("error") {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(250));
    }
    let status = element(&dom, "status");
    let errors = element(&dom, "errors");
    println!("status: {status}\nerrors: {errors}");
    assert!(errors.trim().is_empty(), "the page logged errors: {errors}");
    let vertices = run.character.template.vertex_count();
    assert!(status.contains(&format!("{vertices} vertices, 19 joints, 8 correctives")), "unexpected status: {status}");

    let painted = chromium(&["--dump-dom"], &format!("{base}&joint=1&correctives=off"));
    let dom = String::from_utf8_lossy(&painted.stdout);
    let status = element(&dom, "status");
    assert!(status.contains("painting") && status.contains("correctives off"), "{status}");
    assert!(element(&dom, "errors").trim().is_empty(), "{dom}");

    let shot = dir.path().join("viewer.png");
    let output = chromium(&[&format!("--screenshot={}", shot.display())], &base);
    assert!(shot.exists(), "no screenshot: {}", String::from_utf8_lossy(&output.stderr));
    let image = image::open(&shot).unwrap().to_rgb8();
    // Below the control panel, count the pixels that differ from the background (#1e2630).
    let background = [0x1e, 0x26, 0x30];
    let (w, h) = image.dimensions();
    let (mut covered, mut total) = (0usize, 0usize);
    for y in h / 4..h {
        for x in 0..w {
            let p = image.get_pixel(x, y).0;
            total += 1;
            if p.iter().zip(background).any(|(a, b)| (*a as i32 - b).abs() > 12) {
                covered += 1;
            }
        }
    }
    let fraction = covered as f64 / total as f64;
    println!("the character covers {:.1}% of the frame below the panel", 100.0 * fraction);
    assert!((0.01..0.6).contains(&fraction), "the character covers {fraction} of the frame");
}
