//! A caption strip under a picture, drawn with a built-in 5 x 7 pixel font (digits, a few capital
//! letters and signs), so recordings need no system font.

use crate::experiment::render::Picture;

/// Glyph width and height in pixels (one pixel of spacing follows each glyph).
const GLYPH: (usize, usize) = (5, 7);

/// Rows of a glyph, top to bottom, `#` set; `None` for a character the font lacks (drawn as a
/// blank).
fn glyph(c: char) -> Option<[&'static str; 7]> {
    Some(match c {
        '0' => [" ### ", "#   #", "#  ##", "# # #", "##  #", "#   #", " ### "],
        '1' => ["  #  ", " ##  ", "  #  ", "  #  ", "  #  ", "  #  ", " ### "],
        '2' => [" ### ", "#   #", "    #", "   # ", "  #  ", " #   ", "#####"],
        '3' => ["#####", "   # ", "  #  ", "   # ", "    #", "#   #", " ### "],
        '4' => ["   # ", "  ## ", " # # ", "#  # ", "#####", "   # ", "   # "],
        '5' => ["#####", "#    ", "#### ", "    #", "    #", "#   #", " ### "],
        '6' => ["  ## ", " #   ", "#    ", "#### ", "#   #", "#   #", " ### "],
        '7' => ["#####", "    #", "   # ", "  #  ", " #   ", " #   ", " #   "],
        '8' => [" ### ", "#   #", "#   #", " ### ", "#   #", "#   #", " ### "],
        '9' => [" ### ", "#   #", "#   #", " ####", "    #", "   # ", " ##  "],
        '.' => ["     ", "     ", "     ", "     ", "     ", " ##  ", " ##  "],
        '+' => ["     ", "  #  ", "  #  ", "#####", "  #  ", "  #  ", "     "],
        '-' => ["     ", "     ", "     ", "#####", "     ", "     ", "     "],
        '/' => ["    #", "    #", "   # ", "  #  ", " #   ", "#    ", "#    "],
        'E' => ["#####", "#    ", "#    ", "#### ", "#    ", "#    ", "#####"],
        'M' => ["#   #", "## ##", "# # #", "# # #", "#   #", "#   #", "#   #"],
        'P' => ["#### ", "#   #", "#   #", "#### ", "#    ", "#    ", "#    "],
        'R' => ["#### ", "#   #", "#   #", "#### ", "# #  ", "#  # ", "#   #"],
        'S' => [" ####", "#    ", "#    ", " ### ", "    #", "    #", "#### "],
        'T' => ["#####", "  #  ", "  #  ", "  #  ", "  #  ", "  #  ", "  #  "],
        'V' => ["#   #", "#   #", "#   #", "#   #", "#   #", " # # ", "  #  "],
        _ => return None,
    })
}

/// Height of the strip [`with_caption`] adds.
pub const CAPTION_HEIGHT: usize = GLYPH.1 + 4;

/// `pic` with a white strip of [`CAPTION_HEIGHT`] rows below it holding `text` in black,
/// left-aligned; characters that do not fit the width are cut. Lower-case letters are drawn as
/// capitals; characters the font lacks as blanks.
pub fn with_caption(pic: &Picture, text: &str) -> Picture {
    let (width, height) = (pic.width, pic.height + CAPTION_HEIGHT);
    let mut rgb = vec![255u8; 3 * width * height];
    rgb[..pic.rgb.len()].copy_from_slice(&pic.rgb);
    let (x0, y0) = (2, pic.height + 2);
    for (i, c) in text.chars().enumerate() {
        let left = x0 + i * (GLYPH.0 + 1);
        if left + GLYPH.0 > width {
            break;
        }
        let Some(rows) = glyph(c.to_ascii_uppercase()) else { continue };
        for (dy, row) in rows.iter().enumerate() {
            for (dx, bit) in row.bytes().enumerate() {
                if bit == b'#' {
                    let p = 3 * ((y0 + dy) * width + left + dx);
                    rgb[p..p + 3].fill(0);
                }
            }
        }
    }
    Picture { width, height, rgb }
}

/// `pic` enlarged `factor` times in each direction (nearest neighbour).
pub fn enlarged(pic: &Picture, factor: usize) -> Picture {
    let factor = factor.max(1);
    let (width, height) = (pic.width * factor, pic.height * factor);
    let mut rgb = Vec::with_capacity(3 * width * height);
    for y in 0..height {
        for x in 0..width {
            let p = 3 * ((y / factor) * pic.width + x / factor);
            rgb.extend_from_slice(&pic.rgb[p..p + 3]);
        }
    }
    Picture { width, height, rgb }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blank(width: usize, height: usize) -> Picture {
        Picture { width, height, rgb: vec![255; 3 * width * height] }
    }

    #[test]
    fn every_glyph_is_five_wide() {
        for c in "0123456789.+-/EMPRSTV".chars() {
            let rows = glyph(c).unwrap();
            assert!(rows.iter().all(|r| r.len() == GLYPH.0), "{c}");
            assert!(rows.iter().any(|r| r.contains('#')), "{c} is empty");
        }
    }

    #[test]
    fn caption_adds_a_strip_and_draws_in_it_only() {
        let pic = blank(40, 10);
        let out = with_caption(&pic, "R +1");
        assert_eq!((out.width, out.height), (40, 10 + CAPTION_HEIGHT));
        assert_eq!(&out.rgb[..pic.rgb.len()], &pic.rgb[..], "the picture itself is untouched");
        let dark = out.rgb.chunks(3).filter(|p| p[0] == 0).count();
        assert!(dark > 10, "text drawn: {dark} dark pixels");
        // Text that does not fit is cut, not wrapped or panicking.
        let cut = with_caption(&blank(8, 4), "123456789");
        assert_eq!(cut.width, 8);
        // Unknown characters are blanks.
        let none = with_caption(&blank(20, 4), "??");
        assert!(none.rgb.chunks(3).all(|p| p[0] == 255));
    }

    #[test]
    fn enlarging_repeats_pixels() {
        let pic = Picture { width: 2, height: 1, rgb: vec![1, 2, 3, 4, 5, 6] };
        let big = enlarged(&pic, 2);
        assert_eq!((big.width, big.height), (4, 2));
        assert_eq!(&big.rgb[..12], &[1, 2, 3, 1, 2, 3, 4, 5, 6, 4, 5, 6]);
        assert_eq!(&big.rgb[12..], &big.rgb[..12]);
    }
}
