//! The SVG plots rendered to PNG with resvg (usvg parses, tiny-skia rasterizes), for slides,
//! issue threads and READMEs where an SVG does not display. Text is set in the system's
//! fonts (fontdb); where none are installed the plot renders without its text.

use std::path::Path;
use std::sync::OnceLock;

use resvg::usvg;

/// The rasterizer, whose `Pixmap` [`render`] returns (decode a written PNG with
/// `tiny_skia::Pixmap::decode_png`).
pub use resvg::tiny_skia;

use crate::error::{Result, SimError};
use crate::export::write_bytes;

/// Families tried, in order, for the plots' `sans-serif` (fontdb maps it to Arial, which
/// Linux systems seldom have); failing all, the first family installed.
const SANS_SERIF: [&str; 6] = [
    "DejaVu Sans",
    "Liberation Sans",
    "Noto Sans",
    "Arial",
    "Helvetica",
    "FreeSans",
];

/// The system fonts, loaded once per process (a few milliseconds to scan).
fn options() -> &'static usvg::Options<'static> {
    static OPTIONS: OnceLock<usvg::Options<'static>> = OnceLock::new();
    OPTIONS.get_or_init(|| {
        let mut options = usvg::Options::default();
        let fonts = options.fontdb_mut();
        fonts.load_system_fonts();
        let installed: Vec<String> = fonts
            .faces()
            .flat_map(|face| face.families.iter().map(|(name, _)| name.clone()))
            .collect();
        let family = SANS_SERIF
            .iter()
            .find(|f| installed.iter().any(|i| i == *f))
            .map(|f| f.to_string())
            .or_else(|| installed.first().cloned());
        if let Some(family) = family {
            fonts.set_sans_serif_family(family);
        }
        options
    })
}

/// `svg` rasterized at its own size (one pixel per SVG unit).
pub fn render(svg: &str) -> Result<tiny_skia::Pixmap> {
    let tree = usvg::Tree::from_str(svg, options()).map_err(|e| SimError::invalid("SVG plot", e.to_string()))?;
    let size = tree.size().to_int_size();
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| SimError::invalid("SVG plot", format!("empty canvas {}x{}", size.width(), size.height())))?;
    resvg::render(&tree, tiny_skia::Transform::identity(), &mut pixmap.as_mut());
    Ok(pixmap)
}

/// Render `svg` and write it to `path` as a PNG (atomically, like every output).
pub fn write_png(path: &Path, svg: &str) -> Result<()> {
    let png = render(svg)?
        .encode_png()
        .map_err(|e| SimError::invalid(format!("PNG {}", path.display()), e.to_string()))?;
    write_bytes(path, &png)
}
