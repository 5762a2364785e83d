//! Anti-aliased PNGs for the report's figures.
//!
//! plotters' bitmap backend draws lines and shapes without anti-aliasing
//! (only its glyphs are smoothed), so bitmap lines looked jagged. Here a
//! figure is drawn by the same code as its SVG, at [`SCALE`] times its size
//! (coordinates, line widths, radii and font sizes scaled) into an RGB
//! buffer, averaged down by a box filter and encoded by plotters' PNG
//! encoder.

use core::convert::Infallible;
use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind,
};

/// Samples per pixel along each axis.
pub const SCALE: u32 = 3;

/// The high-resolution RGB canvas. Only `draw_pixel` is its own (with alpha
/// blending): lines, polygons, circles and text go through plotters' own
/// rasteriser, the trait's default methods.
struct Canvas<'a> {
    size: (u32, u32),
    rgb: &'a mut [u8],
}

impl DrawingBackend for Canvas<'_> {
    type ErrorType = Infallible;

    fn get_size(&self) -> (u32, u32) {
        self.size
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Infallible>> {
        Ok(())
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Infallible>> {
        Ok(())
    }

    fn draw_pixel(
        &mut self,
        (x, y): BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Infallible>> {
        let (w, h) = self.size;
        if x < 0 || y < 0 || x as u32 >= w || y as u32 >= h || color.alpha <= 0.0 {
            return Ok(());
        }
        let i = 3 * (y as usize * w as usize + x as usize);
        let a = color.alpha.min(1.0);
        let (r, g, b) = color.rgb;
        for (dst, src) in self.rgb[i..i + 3].iter_mut().zip([r, g, b]) {
            *dst = (f64::from(src) * a + f64::from(*dst) * (1.0 - a)).round() as u8;
        }
        Ok(())
    }
}

/// A style with its line width scaled to the canvas.
struct Scaled<'s, S>(&'s S);

impl<S: BackendStyle> BackendStyle for Scaled<'_, S> {
    fn color(&self) -> BackendColor {
        self.0.color()
    }

    fn stroke_width(&self) -> u32 {
        self.0.stroke_width() * SCALE
    }
}

/// A pixel's centre on the canvas.
fn centre((x, y): BackendCoord) -> BackendCoord {
    let s = SCALE as i32;
    (x * s + s / 2, y * s + s / 2)
}

/// A text style at the canvas's scale.
fn scaled_text<'s, T: BackendTextStyle>(style: &'s T) -> TextStyle<'s> {
    let font = FontDesc::new(
        style.family(),
        style.size() * f64::from(SCALE),
        style.style(),
    )
    .transform(style.transform());
    TextStyle {
        font,
        color: style.color(),
        pos: style.anchor(),
    }
}

/// A plotters backend of the figure's size that draws on a [`Canvas`]
/// [`SCALE`] times larger.
pub struct Supersampled<'a> {
    size: (u32, u32),
    canvas: Canvas<'a>,
}

impl DrawingBackend for Supersampled<'_> {
    type ErrorType = Infallible;

    fn get_size(&self) -> (u32, u32) {
        self.size
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Infallible>> {
        Ok(())
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Infallible>> {
        Ok(())
    }

    fn draw_pixel(
        &mut self,
        (x, y): BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Infallible>> {
        let s = SCALE as i32;
        for dy in 0..s {
            for dx in 0..s {
                self.canvas.draw_pixel((x * s + dx, y * s + dy), color)?;
            }
        }
        Ok(())
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Infallible>> {
        // A width-1 line is drawn as a thin polygon, so it is SCALE samples wide.
        self.canvas
            .draw_path([centre(from), centre(to)], &Scaled(style))
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Infallible>> {
        let s = SCALE as i32;
        if fill {
            // Whole pixels: from the first one's corner to the last one's.
            let lo = (upper_left.0 * s, upper_left.1 * s);
            let hi = (bottom_right.0 * s + s - 1, bottom_right.1 * s + s - 1);
            self.canvas.draw_rect(lo, hi, style, true)
        } else {
            let (a, b) = (centre(upper_left), centre(bottom_right));
            self.canvas
                .draw_path([a, (b.0, a.1), b, (a.0, b.1), a], &Scaled(style))
        }
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Infallible>> {
        self.canvas
            .draw_path(path.into_iter().map(centre), &Scaled(style))
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Infallible>> {
        self.canvas
            .draw_circle(centre(center), radius * SCALE, &Scaled(style), fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Infallible>> {
        self.canvas
            .fill_polygon(vert.into_iter().map(centre), style)
    }

    fn draw_text<T: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &T,
        (x, y): BackendCoord,
    ) -> Result<(), DrawingErrorKind<Infallible>> {
        let s = SCALE as i32;
        self.canvas
            .draw_text(text, &scaled_text(style), (x * s, y * s))
    }

    fn estimate_text_size<T: BackendTextStyle>(
        &self,
        text: &str,
        style: &T,
    ) -> Result<(u32, u32), DrawingErrorKind<Infallible>> {
        let (w, h) = self.canvas.estimate_text_size(text, &scaled_text(style))?;
        Ok((w.div_ceil(SCALE), h.div_ceil(SCALE)))
    }
}

/// Averages each `SCALE × SCALE` block of `hi` (`SCALE` times `size`) into
/// one pixel.
fn downsample(hi: &[u8], (w, h): (u32, u32)) -> Vec<u8> {
    let (w, h, s) = (w as usize, h as usize, SCALE as usize);
    let mut out = vec![0u8; 3 * w * h];
    for y in 0..h {
        for x in 0..w {
            let mut sum = [0u32; 3];
            for dy in 0..s {
                let row = (y * s + dy) * w * s;
                for dx in 0..s {
                    let i = 3 * (row + x * s + dx);
                    for (c, v) in sum.iter_mut().zip(&hi[i..i + 3]) {
                        *c += u32::from(*v);
                    }
                }
            }
            let n = (s * s) as u32;
            let o = 3 * (y * w + x);
            for (dst, c) in out[o..o + 3].iter_mut().zip(sum) {
                *dst = ((c + n / 2) / n) as u8;
            }
        }
    }
    out
}

/// Draws a figure of `size` pixels with `draw` (on a white background) and
/// writes it to `path` as an anti-aliased PNG.
pub fn write_png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<Supersampled<'_>, Shift>) -> Result<()>,
) -> Result<()> {
    let hi_size = (size.0 * SCALE, size.1 * SCALE);
    let mut hi = vec![255u8; 3 * hi_size.0 as usize * hi_size.1 as usize];
    {
        let root = Supersampled {
            size,
            canvas: Canvas {
                size: hi_size,
                rgb: &mut hi,
            },
        }
        .into_drawing_area();
        draw(&root)?;
    }
    let rgb = downsample(&hi, size);
    let draw_err = |e| anyhow!("writing {}: {e:?}", path.display());
    let mut png = BitMapBackend::new(path, size);
    png.blit_bitmap((0, 0), size, &rgb).map_err(draw_err)?;
    png.present().map_err(draw_err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_diagonal_line_gets_intermediate_shades() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let path = dir.path().join("line.png");
        write_png(&path, (40, 40), |area| {
            area.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
            area.draw(&PathElement::new(
                vec![(2, 5), (37, 30)],
                ShapeStyle::from(&BLACK).stroke_width(2),
            ))
            .map_err(|e| anyhow!("{e:?}"))?;
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(&bytes[1..4], b"PNG");
        // Draw the same line into a buffer and look at its shades.
        let mut hi = vec![255u8; 3 * 120 * 120];
        {
            let root = Supersampled {
                size: (40, 40),
                canvas: Canvas {
                    size: (120, 120),
                    rgb: &mut hi,
                },
            }
            .into_drawing_area();
            root.draw(&PathElement::new(
                vec![(2, 5), (37, 30)],
                ShapeStyle::from(&BLACK).stroke_width(2),
            ))
            .unwrap_or_else(|e| panic!("{e:?}"));
        }
        let rgb = downsample(&hi, (40, 40));
        let greys: alloc::collections::BTreeSet<u8> = rgb.chunks(3).map(|p| p[0]).collect();
        assert!(
            greys.contains(&0) || greys.iter().any(|g| *g < 40),
            "{greys:?}"
        );
        let partial = greys.iter().filter(|g| **g > 20 && **g < 235).count();
        assert!(partial >= 3, "no anti-aliased edge pixels: {greys:?}");
    }

    #[test]
    fn text_is_measured_at_the_figure_scale() {
        let mut hi = vec![255u8; 3 * 300 * 300];
        let backend = Supersampled {
            size: (100, 100),
            canvas: Canvas {
                size: (300, 300),
                rgb: &mut hi,
            },
        };
        crate::report::figures::register_font().unwrap_or_else(|e| panic!("{e}"));
        let style = TextStyle::from((crate::report::figures::FONT, 16).into_font());
        let (w, h) = backend
            .estimate_text_size("Control error", &style)
            .unwrap_or_else(|e| panic!("{e:?}"));
        assert!(w > 40 && w < 200 && h > 5 && h < 40, "{w} x {h}");
    }
}
