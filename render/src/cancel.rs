//! Cancelling a render from another thread: a [`Cancel`] is a shared flag that the
//! caller sets (the server does so when the client that asked for a preview has gone)
//! and that the renderers read between passes, between panels and, on the CPU, per
//! pixel. A cancelled render returns [`crate::RenderError::Cancelled`] and no image.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A flag shared by a render and whoever may call it off. Clones share the flag; the
/// default is a fresh flag that nobody has set.
#[derive(Debug, Clone, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// Calls the render off: it stops at its next check.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// `Err(Cancelled)` once the render has been called off.
    pub fn check(&self) -> crate::Result<()> {
        if self.is_cancelled() {
            Err(crate::RenderError::Cancelled)
        } else {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clones_share_the_flag() {
        let cancel = Cancel::default();
        let seen_by_the_render = cancel.clone();
        assert!(seen_by_the_render.check().is_ok());
        cancel.cancel();
        assert!(seen_by_the_render.is_cancelled());
        assert!(matches!(
            seen_by_the_render.check(),
            Err(crate::RenderError::Cancelled)
        ));
        assert!(!Cancel::default().is_cancelled(), "a new flag is not set");
    }

    use crate::fixtures::sphere_under_the_sky;

    /// A progressive render that would never end (no noise target, no time budget, a
    /// million samples) ends as soon as another thread calls it off; a render called
    /// off before it starts draws nothing; the same scene renders with a fresh flag.
    #[test]
    fn a_cancelled_render_stops_and_returns_no_image() {
        let renderer = crate::Renderer::cpu("test");
        let mut endless = sphere_under_the_sky(32);
        endless.env.as_mut().expect("env").progressive = Some(crate::scene::Progressive {
            target_noise_srgb8: 0.0,
            budget_ms: f64::INFINITY,
            max_samples_per_pixel: 1 << 20,
        });
        let cancel = Cancel::default();
        let caller = cancel.clone();
        let leaving = std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(300));
            caller.cancel();
        });
        let outcome = renderer.render_cancellable(&endless, &cancel);
        leaving.join().expect("thread");
        assert!(
            matches!(outcome, Err(crate::RenderError::Cancelled)),
            "{outcome:?}"
        );

        let fixed = sphere_under_the_sky(16);
        let called_off = Cancel::default();
        called_off.cancel();
        assert!(matches!(
            renderer.render_cancellable(&fixed, &called_off),
            Err(crate::RenderError::Cancelled)
        ));
        assert!(matches!(
            crate::cpu::render_cancellable(&fixed, &called_off),
            Err(crate::RenderError::Cancelled)
        ));
        let frame = renderer
            .render_cancellable(&fixed, &Cancel::default())
            .expect("an uncancelled render");
        assert_eq!(frame.image.pixels.len(), 16 * 16);
    }
}
