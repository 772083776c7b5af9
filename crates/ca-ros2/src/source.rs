//! [`DdsDepthSource`]: ca-control's [`DepthSource`] over a ROS 2 depth image and its
//! camera_info. Runs on the realtime driver's sensor thread.

use std::sync::Arc;

use anyhow::Result;
use ca_control::{CapturedFrame, DepthSource};
use ca_depth::Camera;
use nalgebra::Isometry3;

use crate::image::decode_depth;
use crate::inputs::{InputFault, InputFaults};
use crate::peer::ReaderEnd;

/// ROS time now (the system clock), ns since the epoch.
pub fn ros_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// Depth frames from DDS. A frame's capture stamp (ROS time) becomes session time by the
/// offset between the system clock and the session clock at capture; frames stamped before
/// the session started or older than `stale_ns` are refused (a fault), and so is every
/// image that fails a check ([`crate::InputFault`]): the controller then sees no fresh
/// frame and stops the arm (its staleness fault).
#[derive(Debug)]
pub struct DdsDepthSource {
    images: ReaderEnd,
    infos: ReaderEnd,
    info_size: Option<(u32, u32)>,
    camera: Camera,
    world_from_camera: Isometry3<f64>,
    faults: Arc<InputFaults>,
    stale_ns: u64,
    last_stamp_ns: u64,
    wait: std::time::Duration,
    offset_ns: Option<u64>,
}

impl DdsDepthSource {
    /// A source on `images` and `infos` for a camera `camera` at `world_from_camera`.
    pub fn new(
        images: ReaderEnd,
        infos: ReaderEnd,
        camera: Camera,
        world_from_camera: Isometry3<f64>,
        faults: Arc<InputFaults>,
        stale_ns: u64,
        frame_period_ns: u64,
    ) -> Self {
        Self {
            images,
            infos,
            info_size: None,
            camera,
            world_from_camera,
            faults,
            stale_ns,
            last_stamp_ns: 0,
            wait: std::time::Duration::from_nanos(frame_period_ns),
            offset_ns: None,
        }
    }

    /// Takes waiting camera_infos; the newest decoded one, if any arrived.
    pub fn poll_info(&mut self) -> Option<ca_record::CameraInfoInput> {
        let p = self.infos.newest()?;
        let decoded = ca_record::wire::decode_camera_info(&p.0);
        self.infos.give_back(p);
        match decoded {
            Ok(info) => {
                self.info_size = Some((info.width, info.height));
                Some(info)
            }
            Err(e) => {
                self.faults.raise(
                    InputFault::CameraInfoMismatch,
                    &format!(
                        "camera_info does not decode: {} at byte {}",
                        e.what, e.offset
                    ),
                );
                None
            }
        }
    }

    /// Sets the image size the camera_info gave (the first one, read before the session).
    pub fn set_info_size(&mut self, size: (u32, u32)) {
        self.info_size = Some(size);
    }

    /// Whether a depth image is waiting (it stays waiting).
    pub fn image_waiting(&self) -> bool {
        !self.images.samples.is_empty()
    }

    /// The refusal counters.
    pub fn faults(&self) -> &Arc<InputFaults> {
        &self.faults
    }
}

impl DepthSource for DdsDepthSource {
    type Scene = ();

    fn camera(&self) -> &Camera {
        &self.camera
    }

    fn world_from_camera(&self) -> &Isometry3<f64> {
        &self.world_from_camera
    }

    fn capture(&mut self, t_ns: u64, _scene: &(), out: &mut CapturedFrame) -> Result<bool> {
        // System clock minus session clock: the smallest difference seen at entry (a call
        // comes a little after its request at `t_ns`; the smallest delay is the truest).
        let offset_now = ros_now_ns().saturating_sub(t_ns);
        let offset_ns = *self
            .offset_ns
            .insert(self.offset_ns.map_or(offset_now, |o| o.min(offset_now)));
        self.poll_info();
        // Waits up to one camera period for the next image (this is the sensor thread):
        // an image is handed on as soon as it arrives, not at the next request.
        let payload = match self.images.newest() {
            Some(p) => p,
            None => match self.images.samples.recv_timeout(self.wait) {
                Ok(p) => p,
                Err(_) => return Ok(false),
            },
        };
        let decoded = decode_depth(&payload.0, self.info_size, out);
        self.images.give_back(payload);
        let header = match decoded {
            Ok(h) => h,
            Err(refusal) => {
                self.faults.raise(refusal.fault, &refusal.detail);
                return Ok(false);
            }
        };
        // Session time of the capture stamp.
        let t_ns = ros_now_ns().saturating_sub(offset_ns);
        let stamp_ns = header.stamp_ns.saturating_sub(offset_ns).min(t_ns);
        if header.stamp_ns <= offset_ns || t_ns - stamp_ns > self.stale_ns || stamp_ns == 0 {
            self.faults.raise(
                InputFault::StaleImage,
                &format!(
                    "image stamped {} ms before now",
                    (t_ns.saturating_sub(stamp_ns)) / 1_000_000
                ),
            );
            return Ok(false);
        }
        if stamp_ns <= self.last_stamp_ns {
            return Ok(false); // the same or an older frame again
        }
        self.last_stamp_ns = stamp_ns;
        out.stamp_ns = stamp_ns;
        Ok(true)
    }
}
