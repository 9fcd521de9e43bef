//! Foreground masks as released captures store them (grey images, possibly lossy video): a
//! threshold at > 127 and only the largest 8-connected foreground component kept, which drops
//! compression specks and stray blobs.

use image::GrayImage;

/// 255 on the largest 8-connected component of pixels > 127, 0 elsewhere.
pub fn clean_mask(mask: &GrayImage) -> GrayImage {
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let on: Vec<bool> = mask.pixels().map(|p| p.0[0] > 127).collect();
    let mut label = vec![0u32; w * h];
    let mut sizes = vec![0usize];
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !on[start] || label[start] != 0 {
            continue;
        }
        let id = sizes.len() as u32;
        sizes.push(0);
        label[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            sizes[id as usize] += 1;
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let n = ny as usize * w + nx as usize;
                    if on[n] && label[n] == 0 {
                        label[n] = id;
                        stack.push(n);
                    }
                }
            }
        }
    }
    let largest = (1..sizes.len()).max_by_key(|&i| sizes[i]).unwrap_or(0) as u32;
    let pixels = label.iter().map(|&l| if l != 0 && l == largest { 255 } else { 0 }).collect();
    GrayImage::from_raw(w as u32, h as u32, pixels).expect("same size")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_largest_component_above_the_threshold() {
        let mut mask = GrayImage::new(10, 10);
        for (x, y) in [(1, 1), (2, 2), (3, 3), (2, 1)] {
            mask.put_pixel(x, y, image::Luma([200]));
        }
        mask.put_pixel(8, 8, image::Luma([255]));
        mask.put_pixel(6, 6, image::Luma([127]));
        let clean = clean_mask(&mask);
        assert_eq!(clean.get_pixel(3, 3).0[0], 255, "diagonal neighbours are connected");
        assert_eq!(clean.get_pixel(8, 8).0[0], 0, "a smaller blob is dropped");
        assert_eq!(clean.get_pixel(6, 6).0[0], 0, "127 is background");
        assert_eq!(clean.pixels().filter(|p| p.0[0] == 255).count(), 4);
    }
}
