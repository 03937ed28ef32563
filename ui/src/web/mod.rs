//! The browser side: the wasm entry point, the WebSocket link and the egui app.

mod app;
mod link;
mod perf;
mod viewer3d;
mod viewer_gpu;

use wasm_bindgen::JsCast as _;
use wasm_bindgen::prelude::wasm_bindgen;

/// Id of the canvas in `index.html`.
const CANVAS_ID: &str = "beeline_canvas";

/// Starts the dashboard on the page's canvas (called by the generated JS on load).
#[wasm_bindgen(start)]
pub fn start() {
    wasm_bindgen_futures::spawn_local(async {
        let Some(canvas) = web_sys::window()
            .and_then(|w| w.document())
            .and_then(|d| d.get_element_by_id(CANVAS_ID))
            .and_then(|e| e.dyn_into::<web_sys::HtmlCanvasElement>().ok())
        else {
            web_sys::console::error_1(&"beeline: no canvas #beeline_canvas".into());
            return;
        };
        let started = eframe::WebRunner::new()
            .start(
                canvas,
                eframe::WebOptions::default(),
                Box::new(|cc| Ok(Box::new(app::Dashboard::new(cc)))),
            )
            .await;
        if let Err(e) = started {
            web_sys::console::error_2(&"beeline: the dashboard did not start:".into(), &e);
        }
    });
}
