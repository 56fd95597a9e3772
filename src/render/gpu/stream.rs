//! Tile streaming: which pages of an asset are resident in the
//! [`TilePool`], decided frame by frame from the camera.
//!
//! How it works: the mesh (and the grids) are loaded before a
//! [`Streamer`] is made; it reads every page's 16-byte header (the pool's
//! shape) and the bounds of each page's triangles, and starts `workers`
//! background threads. Each frame, [`Streamer::update`] projects every
//! page's bounds with the frame's camera: a page outside the frustum has
//! priority 0, one inside `1 +` the pixels its projected bounds cover
//! (clamped to the image; the whole image when the bounds straddle the
//! eye's plane). It then uploads the pages the workers have decoded, in
//! the order they were requested, within `upload_bytes_per_frame` (at
//! least one a frame), evicting for each one, when the pool is full, the
//! resident page of lowest priority, least recently visible first (and
//! none of a priority equal or higher: the arrival is dropped instead). Last
//! it requests the visible pages that are not resident, highest priority
//! first, while fewer than `max_in_flight` are on their way and the pool
//! has (or can evict for) room. The workers read a page's chunk through
//! [`crate::format::reader`] (one read, CRC and zstd), lay its level 0 out
//! in the codec the pool planned for it ([`super::pages::read_page`]: the
//! stored codes, or OCT16 decoded on the CPU) and send it back over a
//! crossbeam channel: nothing is read or laid out on the render thread.
//! Input: assets (one, or a scene's: [`Streamer::for_sources`]), their
//! meshes, a byte budget and one camera a frame. Output: the pool (whose bind group the forward pass binds) and
//! [`StreamCounters`]. Memory on the host: at most `max_in_flight` decoded
//! page images (each at most the pool's layer size) plus their stored bytes
//! while a worker reads them; on the device, the pool's budget. Threads:
//! the caller's (render) thread and `workers` decoders.
//!
//! [`scene_tiles`] (in [`super::scene_stream`]) is the headless render's
//! use: every tiled asset of a scene streamed into one pool for one camera
//! until full detail.
//!
//! Determinism: every decision is a function of the cameras given and of
//! which decoded pages have arrived. With `wait` set, each update first
//! waits for all the pages it has requested, so that the same sequence of
//! cameras gives the same residency, frame by frame (what the tests and
//! the measurement's replay use); without it a frame takes what has
//! arrived and never blocks.

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;
use std::thread::JoinHandle;

use crossbeam_channel::{Receiver, Sender};
use glam::{Mat4, Vec3};
use serde::Serialize;

use crate::format::tiles::codec::TexelCodec;
use crate::format::{Asset, Mesh, RangeSource};
use crate::render::camera::Camera;

pub use super::scene_stream::{
    scene_streamer, scene_tiles, SceneStreamer, SceneTiles, TileStreamReport,
};

use super::pages::{read_page, GpuCodec, PageImage, PoolFormat, TileUpload};
use super::tiles::{page_shapes, PageShape, PoolObject, TileError, TilePool, FRAME_BYTES};
use super::Gpu;

/// How the streamer paces itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamParams {
    /// Image bytes (texels and frames) uploaded in one frame at most (at least one page a
    /// frame is uploaded whatever its size, so that streaming progresses).
    pub upload_bytes_per_frame: u64,
    /// Pages requested or decoded and not yet uploaded, at most.
    pub max_in_flight: usize,
    /// Decoding threads (at least one).
    pub workers: usize,
    /// The stored codecs where the device samples them, or all decoded.
    pub upload: TileUpload,
}

impl Default for StreamParams {
    fn default() -> Self {
        StreamParams {
            upload_bytes_per_frame: 16 << 20,
            max_in_flight: 8,
            workers: 1,
            upload: TileUpload::AsStored,
        }
    }
}

/// The camera of one frame, as the streamer needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameView {
    /// Object space to wgpu clip space (`x, y` in `[-w, w]`, `z` in `[0, w]`).
    pub view_projection: Mat4,
    pub width: u32,
    pub height: u32,
}

impl FrameView {
    /// The view of `camera` (its clip space is wgpu's) looking at an
    /// object placed by `model`.
    pub fn new(camera: &Camera, model: Mat4) -> Self {
        FrameView {
            view_projection: camera.view_projection() * model,
            width: camera.width(),
            height: camera.height(),
        }
    }
}

/// What the streamer has done, cumulative where it says so.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct StreamCounters {
    /// Frames updated.
    pub frame: u64,
    /// Device bytes of the resident pages (their pool layers).
    pub resident_bytes: u64,
    /// Device bytes of the whole pool (the budget, rounded down to layers).
    pub pool_bytes: u64,
    pub pages_resident: u32,
    /// Pages the pool holds at once.
    pub pages_capacity: u32,
    /// Pages requested from the decoders, cumulative.
    pub pages_requested: u64,
    /// Pages evicted to make room, cumulative.
    pub pages_evicted: u64,
    /// Decoded pages not uploaded because nothing less useful could be
    /// evicted by the time they arrived, cumulative.
    pub pages_dropped: u64,
    /// Pages whose reading failed (never requested again).
    pub pages_failed: u32,
    /// Image bytes (texels and frames) uploaded, cumulative.
    pub bytes_uploaded: u64,
    /// Pages in the frustum this frame, and how many of them are resident.
    pub pages_visible: u32,
    pub pages_visible_resident: u32,
    /// Requested and not yet uploaded.
    pub pages_in_flight: u32,
    /// Every page this frame needs is resident: all visible ones, or, when
    /// they outnumber the pool, a full pool of visible pages none of which
    /// is of lower priority than a visible page left out.
    pub full_detail: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    Absent,
    InFlight,
    Ready,
    Resident,
    Failed,
}

#[derive(Debug, Clone)]
struct Page {
    lo: Vec3,
    hi: Vec3,
    /// Whether any triangle uses the page (others are never requested).
    used: bool,
    state: State,
    priority: f32,
    last_used: u64,
}

struct Request {
    seq: u64,
    index: u32,
    shape: PageShape,
    codec: GpuCodec,
    format: PoolFormat,
}

struct Arrival {
    seq: u64,
    index: u32,
    result: Result<PageImage, TileError>,
}

/// One asset whose tiles a [`Streamer`] streams: its mesh (loaded), the
/// draw's id of its first triangle, and its mesh frame to the world frame.
pub struct StreamSource<'a, S> {
    pub asset: Arc<Asset<S>>,
    pub mesh: &'a Mesh,
    pub first_triangle: u32,
    pub model: Mat4,
}

/// Streams the tile pages of one asset, or of a scene's, into a [`TilePool`].
pub struct Streamer {
    pool: TilePool,
    pages: Vec<Page>,
    requests: Option<Sender<Request>>,
    arrivals: Receiver<Arrival>,
    workers: Vec<JoinHandle<()>>,
    /// Decoded pages waiting for upload, by request order.
    ready: BTreeMap<u64, (u32, PageImage)>,
    seq: u64,
    in_flight: usize,
    params: StreamParams,
    counters: StreamCounters,
    failures: Vec<TileError>,
}

impl std::fmt::Debug for Streamer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Streamer")
            .field("pages", &self.pages.len())
            .field("params", &self.params)
            .field("counters", &self.counters)
            .finish()
    }
}

impl Streamer {
    /// A streamer of `asset`'s pages for `mesh` (the asset's, already
    /// loaded, its triangle `k` the draw's `first_triangle + k`: see
    /// [`TilePool::new`]) within `budget` bytes of device memory for
    /// texels. Reads the page headers; no page is resident yet.
    pub fn new<S>(
        gpu: &Gpu,
        asset: Arc<Asset<S>>,
        mesh: &Mesh,
        first_triangle: u32,
        budget: u64,
        params: StreamParams,
    ) -> Result<Self, TileError>
    where
        S: RangeSource + Send + Sync + 'static,
    {
        let source = StreamSource {
            asset,
            mesh,
            first_triangle,
            model: Mat4::IDENTITY,
        };
        Self::for_sources(gpu, vec![source], budget, params)
    }

    /// A streamer of several assets' pages into one pool within one
    /// `budget` (a scene's tiled objects): each page's bounds are placed in
    /// the world by its source's `model`, so that [`Streamer::update`]'s
    /// views carry the camera alone (`FrameView::new(camera,
    /// Mat4::IDENTITY)`); the pool's object `k` is `sources[k]`.
    pub fn for_sources<S>(
        gpu: &Gpu,
        sources: Vec<StreamSource<'_, S>>,
        budget: u64,
        params: StreamParams,
    ) -> Result<Self, TileError>
    where
        S: RangeSource + Send + Sync + 'static,
    {
        // A page whose header cannot be read stays out (no tiles: its
        // triangles shade with vertex normals), reported in `failures`.
        let mut failures = Vec::new();
        let mut shapes: Vec<PageShape> = Vec::new();
        let mut owner: Vec<usize> = Vec::new();
        let mut objects = Vec::new();
        for (k, src) in sources.iter().enumerate() {
            let before = shapes.len();
            for (id, s) in src
                .asset
                .tile_pages()
                .into_iter()
                .zip(page_shapes(&src.asset))
            {
                shapes.push(s.unwrap_or_else(|e| {
                    failures.push(e);
                    PageShape {
                        id,
                        resolution: 1,
                        tiles: 0,
                        codec: TexelCodec::Oct16,
                    }
                }));
                owner.push(k);
            }
            objects.push(PoolObject {
                mesh: src.mesh,
                first_triangle: src.first_triangle,
                pages: shapes.len() - before,
            });
        }
        let pool = TilePool::for_objects(gpu, &objects, &shapes, budget, params.upload)?;
        let mut pages = vec![
            Page {
                lo: Vec3::splat(f32::INFINITY),
                hi: Vec3::splat(f32::NEG_INFINITY),
                used: false,
                state: State::Absent,
                priority: 0.0,
                last_used: 0,
            };
            shapes.len()
        ];
        for (p, s) in pages.iter_mut().zip(&shapes) {
            if s.tiles == 0 {
                p.state = State::Failed;
            }
        }
        for (k, src) in sources.iter().enumerate() {
            let index: HashMap<u32, usize> = (0..shapes.len())
                .filter(|&i| owner[i] == k)
                .map(|i| (shapes[i].id, i))
                .collect();
            let mesh = src.mesh;
            for (tri, a) in mesh.triangles.iter().zip(&mesh.tiles) {
                let Some(p) = index.get(&a.page).and_then(|&i| pages.get_mut(i)) else {
                    continue;
                };
                for &v in tri {
                    if let Some(&q) = mesh.positions.get(v as usize) {
                        let q = src.model.transform_point3(Vec3::from(q));
                        p.lo = p.lo.min(q);
                        p.hi = p.hi.max(q);
                        p.used = true;
                    }
                }
            }
        }
        let assets: Vec<Arc<Asset<S>>> = sources.iter().map(|s| Arc::clone(&s.asset)).collect();
        let owner = Arc::new(owner);
        let (requests, inbox) = crossbeam_channel::unbounded::<Request>();
        let (outbox, arrivals) = crossbeam_channel::unbounded::<Arrival>();
        let mut workers = Vec::new();
        for k in 0..params.workers.max(1) {
            let (inbox, outbox) = (inbox.clone(), outbox.clone());
            let (assets, owner) = (assets.clone(), Arc::clone(&owner));
            let spawned = std::thread::Builder::new()
                .name(format!("ivga-tiles-{k}"))
                .spawn(move || {
                    for r in inbox {
                        let result = match owner.get(r.index as usize).and_then(|&k| assets.get(k))
                        {
                            Some(asset) => read_page(asset, r.shape, r.codec, r.format),
                            None => Err(TileError::UnknownPage {
                                index: r.index,
                                pages: owner.len(),
                            }),
                        };
                        let arrival = Arrival {
                            seq: r.seq,
                            index: r.index,
                            result,
                        };
                        if outbox.send(arrival).is_err() {
                            break;
                        }
                    }
                });
            match spawned {
                Ok(h) => workers.push(h),
                Err(_) if !workers.is_empty() => break,
                Err(_) => return Err(TileError::WorkerStopped),
            }
        }
        let counters = StreamCounters {
            pool_bytes: pool.pool_bytes(),
            pages_capacity: pool.capacity(),
            ..Default::default()
        };
        Ok(Streamer {
            pool,
            pages,
            requests: Some(requests),
            arrivals,
            workers,
            ready: BTreeMap::new(),
            seq: 0,
            in_flight: 0,
            params,
            counters,
            failures,
        })
    }

    /// The pool whose bind group the forward pass binds at `@group(3)`.
    pub fn pool(&self) -> &TilePool {
        &self.pool
    }

    pub fn counters(&self) -> StreamCounters {
        self.counters
    }

    /// The errors of the pages that could not be read, in arrival order
    /// (those triangles keep their vertex normals).
    pub fn failures(&self) -> &[TileError] {
        &self.failures
    }

    /// Whether page `index` (in the pool's page list) is resident.
    pub fn is_resident(&self, index: u32) -> bool {
        self.pool.layer_of(index).is_some()
    }

    /// One frame's streaming for `view`: priorities, uploads of what has
    /// arrived (all requested pages first when `wait`), evictions, new
    /// requests, and the page table flushed to the device. Call before
    /// recording the frame's draw.
    pub fn update(
        &mut self,
        gpu: &Gpu,
        view: &FrameView,
        wait: bool,
    ) -> Result<StreamCounters, TileError> {
        self.counters.frame += 1;
        let frame = self.counters.frame;
        for p in &mut self.pages {
            p.priority = if p.used {
                screen_priority(p.lo, p.hi, view)
            } else {
                0.0
            };
            if p.priority > 0.0 && p.state == State::Resident {
                p.last_used = frame;
            }
        }
        self.collect(wait)?;
        self.upload(&gpu.queue, frame);
        self.request();
        self.pool.flush(&gpu.queue);
        self.count();
        Ok(self.counters)
    }

    /// Takes the decoded pages off the channel (blocking until none is in
    /// flight when `wait`).
    fn collect(&mut self, wait: bool) -> Result<(), TileError> {
        loop {
            let a = if wait && self.in_flight > 0 {
                self.arrivals.recv().map_err(|_| TileError::WorkerStopped)?
            } else {
                match self.arrivals.try_recv() {
                    Ok(a) => a,
                    Err(crossbeam_channel::TryRecvError::Empty) => return Ok(()),
                    Err(crossbeam_channel::TryRecvError::Disconnected) => {
                        return Err(TileError::WorkerStopped)
                    }
                }
            };
            self.in_flight = self.in_flight.saturating_sub(1);
            let Some(page) = self.pages.get_mut(a.index as usize) else {
                continue;
            };
            match a
                .result
                .and_then(|image| self.pool.check(a.index, &image).map(|()| image))
            {
                Ok(image) => {
                    page.state = State::Ready;
                    self.ready.insert(a.seq, (a.index, image));
                }
                Err(e) => {
                    page.state = State::Failed;
                    self.failures.push(e);
                }
            }
        }
    }

    /// Uploads ready pages in request order within the frame's budget.
    fn upload(&mut self, queue: &wgpu::Queue, frame: u64) {
        let mut left = self.params.upload_bytes_per_frame;
        let mut any = false;
        while let Some(entry) = self.ready.first_entry() {
            let bytes = image_bytes(&entry.get().1);
            if any && bytes > left {
                break;
            }
            let (index, image) = entry.remove();
            let i = index as usize;
            let priority = self.pages.get(i).map_or(0.0, |p| p.priority);
            if !self.pool.has_free_layer() {
                match self.victim(priority) {
                    Some(v) => {
                        self.pool.evict(v);
                        if let Some(p) = self.pages.get_mut(v as usize) {
                            p.state = State::Absent;
                        }
                        self.counters.pages_evicted += 1;
                    }
                    None => {
                        if let Some(p) = self.pages.get_mut(i) {
                            p.state = State::Absent;
                        }
                        self.counters.pages_dropped += 1;
                        continue;
                    }
                }
            }
            let Some(p) = self.pages.get_mut(i) else {
                continue;
            };
            match self.pool.upload(queue, index, &image) {
                Ok(_) => {
                    p.state = State::Resident;
                    p.last_used = frame;
                    self.counters.bytes_uploaded += bytes;
                    left = left.saturating_sub(bytes);
                    any = true;
                }
                Err(e) => {
                    p.state = State::Failed;
                    self.failures.push(e);
                }
            }
        }
    }

    /// The eviction order of resident page `i`: lowest priority, then
    /// least recently visible, then lowest index (a total order).
    fn eviction_key(&self, i: usize) -> (f32, u64, usize) {
        let p = &self.pages[i];
        (p.priority, p.last_used, i)
    }

    fn resident_by_eviction_order(&self) -> Vec<usize> {
        let mut r: Vec<usize> = (0..self.pages.len())
            .filter(|&i| self.pages[i].state == State::Resident)
            .collect();
        r.sort_by(|&a, &b| {
            let (ka, kb) = (self.eviction_key(a), self.eviction_key(b));
            ka.0.total_cmp(&kb.0)
                .then(ka.1.cmp(&kb.1))
                .then(ka.2.cmp(&kb.2))
        });
        r
    }

    /// The resident page to evict for a page of `priority`: the first in
    /// eviction order, if its priority is lower.
    fn victim(&self, priority: f32) -> Option<u32> {
        let v = *self.resident_by_eviction_order().first()?;
        (self.pages[v].priority < priority).then_some(v as u32)
    }

    /// Requests the visible absent pages, highest priority first.
    fn request(&mut self) {
        let Some(tx) = &self.requests else { return };
        let mut wanted: Vec<usize> = (0..self.pages.len())
            .filter(|&i| self.pages[i].priority > 0.0 && self.pages[i].state == State::Absent)
            .collect();
        wanted.sort_by(|&a, &b| {
            let (pa, pb) = (self.pages[a].priority, self.pages[b].priority);
            pb.total_cmp(&pa).then(a.cmp(&b))
        });
        let evictable = self.resident_by_eviction_order();
        let mut next_victim = 0;
        let mut committed = self.pool.resident() as usize + self.in_flight + self.ready.len();
        let capacity = self.pool.capacity() as usize;
        let shapes = self.pool.shapes();
        let format = self.pool.format();
        let mut sent = Vec::new();
        for i in wanted {
            if self.in_flight + self.ready.len() + sent.len() >= self.params.max_in_flight {
                break;
            }
            let priority = self.pages[i].priority;
            if committed < capacity {
                committed += 1;
            } else if evictable
                .get(next_victim)
                .is_some_and(|&v| self.pages[v].priority < priority)
            {
                next_victim += 1;
            } else {
                break;
            }
            let (Some(&shape), Some(codec)) = (shapes.get(i), self.pool.codec_of(i as u32)) else {
                continue;
            };
            self.seq += 1;
            let r = Request {
                seq: self.seq,
                index: i as u32,
                shape,
                codec,
                format,
            };
            if tx.send(r).is_err() {
                break;
            }
            sent.push(i);
        }
        for i in sent {
            self.pages[i].state = State::InFlight;
            self.in_flight += 1;
            self.counters.pages_requested += 1;
        }
    }

    fn count(&mut self) {
        let c = &mut self.counters;
        c.pages_resident = self.pool.resident();
        c.resident_bytes = u64::from(c.pages_resident) * self.pool.layer_bytes();
        c.pages_in_flight = (self.in_flight + self.ready.len()) as u32;
        c.pages_failed = self.failures.len() as u32;
        let (mut visible, mut resident) = (0u32, 0u32);
        let mut lowest_resident = f32::INFINITY;
        let mut highest_absent = 0.0f32;
        for p in self.pages.iter().filter(|p| p.priority > 0.0) {
            visible += 1;
            match p.state {
                State::Resident => {
                    resident += 1;
                    lowest_resident = lowest_resident.min(p.priority);
                }
                // A failed page will never be resident: it needs nothing more.
                State::Failed => visible -= 1,
                _ => highest_absent = highest_absent.max(p.priority),
            }
        }
        c.pages_visible = visible;
        c.pages_visible_resident = resident;
        c.full_detail = resident == visible
            || (resident == self.pool.capacity() && highest_absent <= lowest_resident);
    }
}

impl Drop for Streamer {
    fn drop(&mut self) {
        // Closing the request channel ends the workers' loops.
        self.requests = None;
        for h in self.workers.drain(..) {
            let _ = h.join();
        }
    }
}

/// Device bytes an upload writes: the image's texels and its frames.
fn image_bytes(image: &PageImage) -> u64 {
    image.texel_bytes() + FRAME_BYTES * image.frames.len() as u64
}

/// A page's priority for `view`: 0 outside the frustum, else `1 +` the
/// pixels its bounds `[lo, hi]` cover on screen.
pub fn screen_priority(lo: Vec3, hi: Vec3, view: &FrameView) -> f32 {
    let corners = (0..8).map(|k| {
        let c = Vec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        );
        view.view_projection * c.extend(1.0)
    });
    let c: Vec<glam::Vec4> = corners.collect();
    // Outside when all corners lie beyond one of the six clip planes.
    let outside = |f: &dyn Fn(&glam::Vec4) -> bool| c.iter().all(f);
    if outside(&|p| p.x < -p.w)
        || outside(&|p| p.x > p.w)
        || outside(&|p| p.y < -p.w)
        || outside(&|p| p.y > p.w)
        || outside(&|p| p.z < 0.0)
        || outside(&|p| p.z > p.w)
        || !c.iter().all(|p| p.is_finite())
    {
        return 0.0;
    }
    let full = view.width as f32 * view.height as f32;
    if c.iter().any(|p| p.w <= f32::EPSILON) {
        return 1.0 + full;
    }
    let (mut x0, mut y0, mut x1, mut y1) = (1.0f32, 1.0f32, -1.0f32, -1.0f32);
    for p in &c {
        let (x, y) = (p.x / p.w, p.y / p.w);
        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
    }
    let (x0, x1) = (x0.clamp(-1.0, 1.0), x1.clamp(-1.0, 1.0));
    let (y0, y1) = (y0.clamp(-1.0, 1.0), y1.clamp(-1.0, 1.0));
    let area = (x1 - x0).max(0.0)
        * 0.5
        * view.width as f32
        * (y1 - y0).max(0.0)
        * 0.5
        * view.height as f32;
    1.0 + area
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view() -> FrameView {
        let cam = Camera::look_at(
            [0.0, 0.0, 5.0],
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            60f32.to_radians(),
            200,
            100,
            0.1,
            100.0,
        )
        .expect("a camera");
        FrameView::new(&cam, Mat4::IDENTITY)
    }

    /// A box behind the eye or off to the side has priority 0; of two boxes
    /// in view the nearer (larger on screen) ranks first; one the eye is
    /// inside covers the whole image.
    #[test]
    fn priority_is_zero_outside_and_grows_with_screen_size() {
        let v = view();
        let at = |c: Vec3, r: f32| screen_priority(c - r, c + r, &v);
        assert_eq!(at(Vec3::new(0.0, 0.0, 10.0), 0.5), 0.0, "behind the eye");
        assert_eq!(at(Vec3::new(50.0, 0.0, 0.0), 0.5), 0.0, "off to the side");
        assert_eq!(
            at(Vec3::new(0.0, 0.0, -200.0), 0.5),
            0.0,
            "past the far plane"
        );
        let near = at(Vec3::new(0.0, 0.0, 2.0), 0.1);
        let far = at(Vec3::new(0.0, 0.0, -2.0), 0.1);
        assert!(near > far && far > 1.0, "{near} {far}");
        assert_eq!(at(Vec3::new(0.0, 0.0, 5.0), 1.0), 1.0 + 200.0 * 100.0);
        // A small box at the centre: its projected square, `2 r f / d` pixels
        // a side with `f = 50 / tan 30deg` and `d = 5 - r` to its front face.
        let r = 0.05f32;
        let f = 50.0 / 30f32.to_radians().tan();
        let side = 2.0 * r * f / (5.0 - r);
        let p = at(Vec3::ZERO, r);
        assert!(
            ((p - 1.0) - side * side).abs() < 1e-3 * side * side,
            "{p} vs {}",
            side * side
        );
    }
}
