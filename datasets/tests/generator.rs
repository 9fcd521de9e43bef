//! The capture generator on CesiumMan: what it writes is a valid capture whose ground truth
//! agrees with its masks, for the clip and for random motion.

use vinecs_datasets::default_capture::cesium_man;
use vinecs_datasets::generator::{GeneratorOptions, MotionSource, generate};
use vinecs_datasets::{Capture, KeyOptions};

fn render(motion: MotionSource) -> (tempfile::TempDir, Capture) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("capture");
    let options = GeneratorOptions { train_frames: 6, test_frames: 4, motion, ..GeneratorOptions::default() };
    generate(&cesium_man().unwrap(), &options, &out, false).unwrap();
    let capture = Capture::open(&out).unwrap();
    (dir, capture)
}

/// Fraction of gt vertex projections (every test frame and view) that land on a foreground
/// pixel, exactly and within one pixel. Vertices on the silhouette lie on the mask's edge, so
/// about half of them fall on the background side of a binary mask: the tolerant count is
/// the meaningful one.
fn inside_fraction(capture: &Capture) -> (f64, f64) {
    let (mut exact, mut near, mut total) = (0usize, 0usize, 0usize);
    for &frame in &capture.subject.test {
        let gt = capture.gt(frame).unwrap().expect("every test frame has a gt mesh");
        for camera in 0..capture.cameras.len() {
            let mask = capture.mask(camera, frame).unwrap();
            let at = |x: i64, y: i64| {
                (0..mask.width as i64).contains(&x)
                    && (0..mask.height as i64).contains(&y)
                    && mask.data[y as usize * mask.width + x as usize]
            };
            let cam = &capture.cameras[camera];
            for &p in &gt.positions {
                total += 1;
                let Some((pixel, _)) = cam.project(p) else {
                    continue;
                };
                let (x, y) = (pixel.x.floor() as i64, pixel.y.floor() as i64);
                exact += at(x, y) as usize;
                near += (-1..=1).any(|dy| (-1..=1).any(|dx| at(x + dx, y + dy))) as usize;
            }
        }
    }
    (exact as f64 / total as f64, near as f64 / total as f64)
}

#[test]
fn clip_capture_is_complete_and_gt_projects_into_masks() {
    let (_dir, capture) = render(MotionSource::Clip);
    assert_eq!(capture.cameras.len(), 8);
    assert_eq!((capture.subject.train.len(), capture.subject.test.len()), (6, 4));
    assert!(capture.has_masks && capture.has_parsing);
    let template = capture.template().unwrap().expect("template/mesh.obj");
    assert_eq!(template.vertex_count(), 3273);
    assert!(template.colors.is_some());
    let (exact, near) = inside_fraction(&capture);
    println!(
        "clip: gt vertex projections inside the masks: {:.3}% exactly, {:.3}% within one pixel",
        100.0 * exact,
        100.0 * near
    );
    assert!(near >= 0.99 && exact >= 0.85, "{exact} {near}");
}

#[test]
fn random_capture_gt_projects_into_masks_and_keyed_masks_agree() {
    let (_dir, capture) = render(MotionSource::Random);
    let (exact, near) = inside_fraction(&capture);
    println!(
        "random: gt vertex projections inside the masks: {:.3}% exactly, {:.3}% within one pixel",
        100.0 * exact,
        100.0 * near
    );
    assert!(near >= 0.99 && exact >= 0.85, "{exact} {near}");
    // Keying the RGB image against the background colour recovers the written mask.
    let frame = capture.subject.train[0];
    let written = capture.mask(0, frame).unwrap();
    let keyed = vinecs_datasets::masks::key_mask(
        &capture.image(0, frame).unwrap(),
        capture.subject.background.unwrap(),
        &KeyOptions::default(),
    );
    assert!(written.iou(&keyed) > 0.98, "IoU {}", written.iou(&keyed));
}

#[test]
fn test_poses_of_random_motion_differ_from_training_poses() {
    let (_dir, capture) = render(MotionSource::Random);
    let spread = |frames: &[u32]| {
        frames
            .iter()
            .map(|f| capture.pose(*f).unwrap().rotations.iter().skip(1).map(|r| r.length()).fold(0.0f32, f32::max))
            .fold(0.0f32, f32::max)
    };
    let (train, test) = (spread(&capture.subject.train), spread(&capture.subject.test));
    // Every test pose differs from every training pose, somewhere in the skeleton.
    let pose_distance = |a: u32, b: u32| {
        let (a, b) = (capture.pose(a).unwrap(), capture.pose(b).unwrap());
        a.rotations.iter().zip(&b.rotations).map(|(p, q)| (*p - *q).length()).fold(0.0f32, f32::max)
    };
    let closest = capture
        .subject
        .test
        .iter()
        .flat_map(|&t| capture.subject.train.iter().map(move |&f| (t, f)))
        .map(|(t, f)| pose_distance(t, f))
        .fold(f32::INFINITY, f32::min);
    assert!(closest > 1e-3, "a test pose repeats a training pose (closest pair {closest} rad apart)");
    assert!(train > 0.05 && test > 0.05, "{train} {test}");
}

#[test]
fn distance_transforms_are_cached_and_reused() {
    let (_dir, capture) = render(MotionSource::Clip);
    let frame = capture.subject.train[0];
    let first = capture.distances(2, frame).unwrap();
    let cache = capture.distance_cache_path(2, frame);
    assert!(cache.exists());
    let stamp = std::fs::metadata(&cache).unwrap().modified().unwrap();
    let second = capture.distances(2, frame).unwrap();
    assert_eq!(std::fs::metadata(&cache).unwrap().modified().unwrap(), stamp, "cache rewritten");
    assert_eq!(first.outside, second.outside);
    let mask = capture.mask(2, frame).unwrap();
    for (k, &m) in mask.data.iter().enumerate() {
        assert_eq!(m, first.outside[k] == 0.0);
        assert_eq!(!m, first.inside[k] == 0.0);
    }

    // A damaged cache (another run's half-written file, a full disk) is made again, not an error.
    let bytes = std::fs::read(&cache).unwrap();
    std::fs::write(&cache, &bytes[..bytes.len() / 2]).unwrap();
    let third = capture.distances(2, frame).unwrap();
    assert_eq!(first.outside, third.outside);
    let replaced = vinecs_datasets::distance_cache::read_distances(&cache).expect("the damaged cache was not replaced");
    assert_eq!((replaced.outside, replaced.inside), (first.outside, first.inside));
}

/// The cache knows what it was made from: a mask replaced by other content with an older
/// time stamp (as `cp -p` leaves it) and another keying tolerance both recompute it.
#[test]
fn distance_cache_follows_mask_content_and_keying_not_time_stamps() {
    let (dir, capture) = render(MotionSource::Clip);
    let frame = capture.subject.train[0];
    let before = capture.distances(2, frame).unwrap();
    let path = capture.mask_path(2, frame);
    std::fs::copy(capture.mask_path(0, frame), &path).unwrap();
    let old = std::time::SystemTime::UNIX_EPOCH + std::time::Duration::from_secs(1_000_000_000);
    std::fs::File::options().write(true).open(&path).unwrap().set_modified(old).unwrap();
    let after = capture.distances(2, frame).unwrap();
    assert!(after.outside != before.outside, "the cache of the replaced mask was reused");
    assert!(after.outside == capture.mask(2, frame).unwrap().distances().outside);

    // Keyed from the images: the tolerance is part of what the cache was made from.
    std::fs::remove_dir_all(dir.path().join("capture/masks")).unwrap();
    let keyed = |tolerance| {
        let capture = Capture::open(&dir.path().join("capture")).unwrap();
        assert!(capture.subject.background.is_some());
        capture.with_key_options(KeyOptions { tolerance, ..KeyOptions::default() })
    };
    let (tight, loose) = (keyed(30.0), keyed(300.0));
    let (tight_mask, loose_mask) = (tight.mask(2, frame).unwrap(), loose.mask(2, frame).unwrap());
    assert!(tight_mask.foreground_count() > loose_mask.foreground_count(), "the two tolerances key alike");
    let a = tight.distances(2, frame).unwrap();
    let b = loose.distances(2, frame).unwrap();
    assert!(a.outside == tight_mask.distances().outside, "tight tolerance: wrong distances");
    assert!(b.outside == loose_mask.distances().outside, "the cache of another tolerance was reused");
    assert!(tight.distances(2, frame).unwrap().outside == a.outside);
}

#[test]
fn dual_quaternion_ground_truth_needs_pose_dependent_weights() {
    use vinecs_datasets::generator::{Deformation, GroundTruthFrames, TEMPLATE_WEIGHTS};
    let dir = tempfile::tempdir().unwrap();
    let character = cesium_man().unwrap();
    let mut captures = Vec::new();
    for deform in [Deformation::Lbs, Deformation::Dqs] {
        let out = dir.path().join(format!("{deform:?}"));
        let options = GeneratorOptions {
            train_frames: 3,
            test_frames: 3,
            views: 2,
            resolution: 64,
            motion: MotionSource::Random,
            deform,
            gt_frames: GroundTruthFrames::All,
            ..GeneratorOptions::default()
        };
        generate(&character, &options, &out, false).unwrap();
        captures.push(Capture::open(&out).unwrap());
    }
    let j = character.skeleton.len();
    // The true weights are written in the template's vertex order.
    let template = captures[0].template().unwrap().unwrap();
    assert_eq!(
        vinecs_datasets::weights_file::read_weights(
            &captures[0].root.join(TEMPLATE_WEIGHTS),
            template.vertex_count(),
            j
        )
        .unwrap(),
        character.weights
    );
    // Every frame has a surface with --gt-frames all; DQS moves blended regions away from LBS
    // (random poses bend joints far enough for millimetres), rigid regions not at all.
    for frame in 0..6u32 {
        let (lbs, dqs) = (captures[0].gt(frame).unwrap().unwrap(), captures[1].gt(frame).unwrap().unwrap());
        let distances: Vec<f32> = lbs.positions.iter().zip(&dqs.positions).map(|(a, b)| a.distance(*b)).collect();
        let largest = distances.iter().copied().fold(0.0, f32::max);
        let median = {
            let mut d = distances.clone();
            d.sort_by(f32::total_cmp);
            d[d.len() / 2]
        };
        assert!(largest > 2e-3, "frame {frame}: DQS within {largest} m of LBS everywhere");
        assert!(
            median < largest / 4.0,
            "frame {frame}: DQS moved most of the body (median {median} m, largest {largest} m)"
        );
    }
}

#[test]
fn perturbed_captures_keep_the_truth_of_canonical_and_test_frames() {
    use vinecs_datasets::perturb::{PerturbOptions, perturb_capture, read_perturbation, rotation_error};
    let (dir, capture) = render(MotionSource::Random);
    let out = dir.path().join("noisy");
    let options = PerturbOptions {
        pose_noise_degrees: 3.0,
        root_noise_meters: 0.01,
        mask_noise_pixels: 2.0,
        pose_noise_frames: 0.0,
        seed: 5,
        test_poses: false,
    };
    let record = perturb_capture(&capture.root, &out, &options).unwrap();
    let noisy = Capture::open(&out).unwrap();
    let (read, truth) = read_perturbation(&noisy).unwrap().expect("a perturbed capture says so");
    assert_eq!(read, record);
    assert_eq!(truth, capture.motion, "the true motion is kept");
    let canonical = capture.subject.canonical_frame;
    assert!(!record.frames.contains(&canonical) && !record.frames.is_empty());
    for &frame in capture.subject.test.iter().chain([&canonical]) {
        assert_eq!(noisy.pose(frame), capture.pose(frame), "frame {frame} keeps its true pose");
        assert_eq!(noisy.mask(0, frame).unwrap(), capture.mask(0, frame).unwrap());
    }
    let errors: Vec<f32> = record
        .frames
        .iter()
        .flat_map(|f| {
            let (a, b) = (capture.pose(*f).unwrap(), noisy.pose(*f).unwrap());
            a.rotations.iter().zip(&b.rotations).map(|(x, y)| rotation_error(*x, *y)).collect::<Vec<_>>()
        })
        .collect();
    let mean_degrees = errors.iter().sum::<f32>() / errors.len() as f32 * 180.0 / std::f32::consts::PI;
    // The mean angle of a 3D Gaussian rotation of 3 degrees per axis is 3 sqrt(8 / pi) = 4.8.
    assert!((3.5..6.0).contains(&mean_degrees), "{mean_degrees}");
    // Every training mask moved by its recorded radius: an erosion loses pixels, a dilation gains.
    let radii = &record.mask_radii[&capture.cameras[0].name];
    for (&frame, &radius) in record.frames.iter().zip(radii) {
        let (before, after) =
            (capture.mask(0, frame).unwrap().foreground_count(), noisy.mask(0, frame).unwrap().foreground_count());
        if radius >= 1.0 {
            assert!(after > before, "frame {frame}: dilated by {radius} but {before} -> {after}");
        } else if radius <= -1.0 {
            assert!(after < before, "frame {frame}: eroded by {radius} but {before} -> {after}");
        }
    }
    // The source is untouched (copies are hard links, perturbed files replaced, not written into).
    assert_eq!(Capture::open(&capture.root).unwrap().motion, capture.motion);
    let error = perturb_capture(&out, &dir.path().join("twice"), &options).unwrap_err().to_string();
    assert!(error.contains("already perturbed"), "{error}");
    // With `test_poses` the test frames' poses are perturbed too, the training frames' as before.
    let with_test = dir.path().join("noisy-test");
    let record = perturb_capture(&capture.root, &with_test, &PerturbOptions { test_poses: true, ..options }).unwrap();
    let perturbed = Capture::open(&with_test).unwrap();
    assert_eq!(record.test_frames, capture.subject.test);
    for &frame in &capture.subject.test {
        assert_ne!(perturbed.pose(frame), capture.pose(frame), "test frame {frame} is perturbed");
    }
    for &frame in capture.subject.train.iter() {
        assert_eq!(perturbed.pose(frame), noisy.pose(frame), "training frame {frame} as without test poses");
    }
}
