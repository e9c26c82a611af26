//! ROS 2 bags in MCAP as a frame source: the image topics (`sensor_msgs/msg/Image`,
//! `sensor_msgs/msg/CompressedImage`), left and right paired by header stamp, the rig from the
//! two `sensor_msgs/msg/CameraInfo`s and `/tf_static`, the rover's pose from `/tf` or
//! `nav_msgs/msg/Odometry`.
//!
//! Opening a bag walks its records once from the start (the summary section is not needed, so a
//! bag whose recorder died before writing it reads the same), decompressing each chunk to learn
//! its messages' topics and stamps; a frame is then read by decompressing its chunk again (the
//! last few are kept), so a bag of any length is never held in memory: records are read from the
//! file at their offsets, one at a time. Chunk CRCs are checked. Every failure is one line naming the bag and what is wrong.
//!
//! - [`cdr`]: the CDR reader (and a writer for the tests);
//! - [`ros`]: the message types, and raw images to pixels;
//! - [`tf`]: the transform tree, looked up at a stamp.

pub mod cdr;
pub mod ros;
pub mod tf;

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};

use mcap::records::{MessageHeader, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use nalgebra::Isometry3;

use crate::error::{Error, Result};
use crate::image::{LoadLimits, LoadedImage, decode_rgb};
use crate::stereo::Rig;
use tf::TfTree;

/// The magic bytes an MCAP file starts (and ends) with.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// True when `path` names an MCAP file (by extension, or by its first bytes).
#[must_use]
pub fn is_bag_path(path: &Path) -> bool {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("mcap")) {
        return true;
    }
    path.is_file()
        && std::fs::File::open(path)
            .and_then(|mut f| {
                let mut head = [0u8; 8];
                std::io::Read::read_exact(&mut f, &mut head).map(|()| head == *MAGIC)
            })
            .unwrap_or(false)
}

/// How to read a bag.
#[derive(Clone, Debug)]
pub struct BagOptions {
    /// The left (or only) camera's image topic; found when unambiguous.
    pub left_topic: Option<String>,
    /// The right camera's image topic; found when unambiguous. `Some("")` reads the left alone.
    pub right_topic: Option<String>,
    /// Largest difference of header stamps for a left and a right image to be a pair (ns).
    pub pair_tolerance_ns: i64,
    /// The rover's frame in the transform tree.
    pub base_frame: String,
    /// The world frame; the root of the rover's branch of the tree when `None`.
    pub world_frame: Option<String>,
    /// The largest record (a chunk, decompressed, or a message) read whole, in bytes: a corrupt
    /// length cannot make cairn allocate more.
    pub max_record_bytes: usize,
}

impl Default for BagOptions {
    fn default() -> Self {
        Self {
            left_topic: None,
            right_topic: None,
            pair_tolerance_ns: 5_000_000,
            base_frame: "base_link".into(),
            world_frame: None,
            max_record_bytes: MAX_RECORD,
        }
    }
}

/// A topic of the bag, for `--list`.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicInfo {
    /// Its name.
    pub topic: String,
    /// Its schema's name (`sensor_msgs/msg/Image`), empty without one.
    pub schema: String,
    /// Its message encoding (`cdr`).
    pub encoding: String,
    /// Messages on it.
    pub count: u64,
}

/// Where a message is: in a chunk (the chunk record's file offset, the message record's offset
/// in the decompressed chunk) or outside any chunk (the record's file offset).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Loc {
    Chunk { chunk: u64, offset: u64 },
    Direct { offset: u64 },
}

/// One image message of a camera topic.
#[derive(Clone, Debug)]
struct ImageRef {
    loc: Loc,
    compressed: bool,
    stamp_ns: i64,
    log_time: u64,
}

/// One frame: a left image, and its right one for a pair.
#[derive(Clone, Debug)]
pub struct BagFrame {
    /// The left image's header stamp (its log time when the stamp is zero), ns.
    pub stamp_ns: i64,
    /// The left message's log time (ns): the recording's own timeline.
    pub log_time_ns: u64,
    /// `topic@seconds.nanoseconds`, unique in the bag: the frame's name in records.
    pub name: String,
    left: ImageRef,
    right: Option<ImageRef>,
    /// The rover's pose in the world at the stamp, when the bag says.
    pub world_from_rover: Option<Isometry3<f64>>,
}

/// An opened bag.
pub struct Bag {
    /// The file.
    pub path: PathBuf,
    file: std::fs::File,
    /// Every topic, in name order.
    pub topics: Vec<TopicInfo>,
    /// The left (or only) image topic.
    pub left_topic: String,
    /// The right image topic of a stereo bag.
    pub right_topic: Option<String>,
    /// The left camera's frame (its images' `frame_id`).
    pub camera_frame: String,
    /// The rover's frame (`--base-frame`).
    pub base_frame: String,
    /// The world frame: given, or the root of the tree above the rover.
    pub world_frame: String,
    /// The frames, in stamp order.
    pub frames: Vec<BagFrame>,
    /// The rig of a stereo bag.
    pub rig: Option<Rig>,
    /// True when the bag has poses for the rover (world positions can be given).
    pub has_poses: bool,
    /// What the user should hear about the bag (unpaired images, missing transforms).
    pub notes: Vec<String>,
    cache: Mutex<ChunkCache>,
    max_record: usize,
}

impl std::fmt::Debug for Bag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bag")
            .field("path", &self.path)
            .field("left_topic", &self.left_topic)
            .field("right_topic", &self.right_topic)
            .field("frames", &self.frames.len())
            .finish_non_exhaustive()
    }
}

/// The largest record cairn reads whole by default (a chunk decompressed, or a message outside
/// chunks): the decoder's allocation limit.
const MAX_RECORD: usize = 1 << 30;

/// `n` bytes of `file` from byte `at`.
fn read_at(file: &std::fs::File, at: u64, n: usize) -> std::io::Result<Vec<u8>> {
    let mut buf = vec![0u8; n];
    #[cfg(unix)]
    std::os::unix::fs::FileExt::read_exact_at(file, &mut buf, at)?;
    #[cfg(not(unix))]
    {
        use std::io::{Read, Seek, SeekFrom};
        let mut f = file.try_clone()?;
        f.seek(SeekFrom::Start(at))?;
        f.read_exact(&mut buf)?;
    }
    Ok(buf)
}

/// Decompressed chunks kept for frame reads (a pair's two images are usually in one chunk).
const CHUNK_CACHE: usize = 4;

/// A decompressed chunk's messages by their offset in it.
type ChunkMessages = Arc<HashMap<u64, Vec<u8>>>;

/// The last chunks decompressed, by the chunk record's file offset, least recently used first.
type ChunkCache = Vec<(u64, ChunkMessages)>;

struct Channel {
    topic: String,
    schema: String,
    encoding: String,
}

/// What the walk over the records found.
#[derive(Default)]
struct Index {
    channels: HashMap<u16, Channel>,
    counts: HashMap<u16, u64>,
    images: HashMap<u16, Vec<ImageRef>>,
    camera_infos: HashMap<u16, Vec<ros::CameraInfoMsg>>,
    tf: TfTree,
    /// Schema names by id.
    schemas: HashMap<u16, String>,
    /// Messages of a known type that did not decode: (topic, error), the first per topic.
    bad: BTreeMap<String, String>,
}

impl Index {
    /// Every topic, in name order.
    fn topics(&self) -> Vec<TopicInfo> {
        let mut topics: Vec<TopicInfo> = self
            .channels
            .iter()
            .map(|(id, c)| TopicInfo {
                topic: c.topic.clone(),
                schema: c.schema.clone(),
                encoding: c.encoding.clone(),
                count: self.counts.get(id).copied().unwrap_or(0),
            })
            .collect();
        topics.sort_by(|a, b| a.topic.cmp(&b.topic));
        topics
    }

    /// Records a schema or channel definition (a schema's name is all cairn needs of it). A
    /// definition that does not parse is left out (its messages then count on no topic).
    fn definition(&mut self, opcode: u8, body: &[u8]) {
        let mut r = Fields(body);
        if opcode == op::SCHEMA {
            if let (Some(id), Some(name)) = (r.u16(), r.string()) {
                self.schemas.insert(id, name);
            }
        } else if let (Some(id), Some(schema_id), Some(topic), Some(encoding)) =
            (r.u16(), r.u16(), r.string(), r.string())
        {
            let schema = self.schemas.get(&schema_id).cloned().unwrap_or_default();
            self.channels.insert(id, Channel { topic, schema, encoding });
        }
    }

    fn message(&mut self, header: &MessageHeader, data: &[u8], loc: Loc) {
        *self.counts.entry(header.channel_id).or_default() += 1;
        let Some(ch) = self.channels.get(&header.channel_id) else { return };
        if ch.encoding != "cdr" {
            return;
        }
        let outcome = match ch.schema.as_str() {
            ros::IMAGE | ros::COMPRESSED_IMAGE => ros::read_header(data).map(|h| {
                let stamp_ns =
                    if h.stamp_ns == 0 { i64::try_from(header.log_time).unwrap_or(i64::MAX) } else { h.stamp_ns };
                let compressed = ch.schema == ros::COMPRESSED_IMAGE;
                let r = ImageRef { loc, compressed, stamp_ns, log_time: header.log_time };
                self.images.entry(header.channel_id).or_default().push(r);
            }),
            ros::CAMERA_INFO => {
                ros::camera_info(data).map(|c| self.camera_infos.entry(header.channel_id).or_default().push(c))
            }
            ros::TF_MESSAGE => {
                let is_static = ch.topic.ends_with("tf_static");
                ros::tf_message(data).map(|ts| ts.into_iter().for_each(|t| self.tf.add(t, is_static)))
            }
            ros::ODOMETRY => ros::odometry(data).map(|t| self.tf.add(t, false)),
            _ => Ok(()),
        };
        if let Err(e) = outcome {
            let topic = ch.topic.clone();
            self.bad.entry(topic).or_insert(e);
        }
    }
}

/// The records of one chunk (`record` is the whole chunk record, opcode and length included),
/// decompressed and CRC-checked: `(opcode, offset in the decompressed chunk, body)`.
fn chunk_records(record: &[u8], cap: usize, mut each: impl FnMut(u8, u64, &[u8])) -> std::result::Result<(), String> {
    // The header's sizes first: the reader allocates what it claims.
    // The header's sizes and strings first, bounded: the reader allocates what they claim.
    let mut h = Fields(record.get(9..).unwrap_or_default());
    let (_start, _end) = (h.u64(), h.u64());
    let uncompressed = h.u64().ok_or("its header is cut short")?;
    let crc = h.u32().ok_or("its header is cut short")?;
    let compression = h.string().ok_or("its header is cut short")?;
    let compressed = h.u64().ok_or("its header is cut short")?;
    if usize::try_from(uncompressed).map_or(true, |n| n > cap) {
        return Err(format!("it claims {uncompressed} bytes uncompressed, over the {cap}-byte limit cairn reads"));
    }
    if compressed > h.0.len() as u64 {
        return Err(format!("it claims {compressed} bytes of data but holds {}", h.0.len()));
    }
    if !["", "zstd", "lz4"].contains(&compression.as_str()) {
        return Err(format!("its compression '{compression}' is not one cairn reads (zstd, lz4 or none)"));
    }
    if compression.is_empty() {
        // Uncompressed: the records are the data, walked here with bounds checks (the crate's
        // reader trusts a record length that runs past the chunk).
        let data = &h.0[..compressed as usize];
        if data.len() as u64 != uncompressed {
            return Err(format!("it holds {} bytes but claims {uncompressed}", data.len()));
        }
        if crc != 0 && crc32fast::hash(data) != crc {
            return Err(format!("its CRC does not match (saved {crc:08x}, computed {:08x})", crc32fast::hash(data)));
        }
        let mut at = 0usize;
        while at < data.len() {
            let head =
                data.get(at..at + 9).ok_or_else(|| format!("a record at byte {at} of the chunk is cut short"))?;
            let len = usize::try_from(le_u64(&head[1..])).ok();
            let body = len
                .and_then(|l| data.get(at + 9..(at + 9).checked_add(l)?))
                .ok_or_else(|| format!("the record at byte {at} of the chunk runs past its end"))?;
            each(head[0], at as u64, body);
            at += 9 + body.len();
        }
        return Ok(());
    }
    let opts = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_validate_chunk_crcs(true)
        .with_record_length_limit(cap);
    let mut reader = LinearReader::new_with_options(opts);
    let mut rest = record;
    let mut offset = 0u64;
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| e.to_string())? {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
            }
            LinearReadEvent::Record { data, opcode } => {
                each(opcode, offset, data);
                offset += 9 + data.len() as u64;
            }
        }
    }
    Ok(())
}

fn le_u64(b: &[u8]) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[..8]);
    u64::from_le_bytes(a)
}

/// Little-endian fields read off the front of a record body, each bounds-checked (an MCAP
/// string's length is checked against what is left before anything is allocated).
struct Fields<'a>(&'a [u8]);

impl Fields<'_> {
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let (head, rest) = self.0.split_first_chunk::<N>()?;
        self.0 = rest;
        Some(*head)
    }

    fn u16(&mut self) -> Option<u16> {
        self.take().map(u16::from_le_bytes)
    }

    fn u32(&mut self) -> Option<u32> {
        self.take().map(u32::from_le_bytes)
    }

    fn u64(&mut self) -> Option<u64> {
        self.take().map(u64::from_le_bytes)
    }

    fn string(&mut self) -> Option<String> {
        let n = self.u32()? as usize;
        let bytes = self.0.get(..n)?;
        self.0 = &self.0[n..];
        String::from_utf8(bytes.to_vec()).ok()
    }
}

/// A message record's header and data.
fn message_record(body: &[u8]) -> Option<(MessageHeader, &[u8])> {
    let mut f = Fields(body);
    let header = MessageHeader { channel_id: f.u16()?, sequence: f.u32()?, log_time: f.u64()?, publish_time: f.u64()? };
    Some((header, f.0))
}

impl Bag {
    /// Opens and indexes a bag.
    pub fn open(path: &Path, opts: &BagOptions) -> Result<Self> {
        Self::open_with(path, opts, false)
    }

    /// [`Bag::open`]; with `accept_damaged`, a bag cut short is read up to its last whole record
    /// (a note says where) instead of refused.
    pub fn open_with(path: &Path, opts: &BagOptions, accept_damaged: bool) -> Result<Self> {
        let (file, index, notes) = Self::scan(path, accept_damaged, opts.max_record_bytes)?;
        Self::from_index(path, file, index, opts, notes)
    }

    /// The bag's topics, with their types and message counts (nothing chosen: `--list`).
    pub fn list(path: &Path, opts: &BagOptions, accept_damaged: bool) -> Result<Vec<TopicInfo>> {
        let (_, index, _) = Self::scan(path, accept_damaged, opts.max_record_bytes)?;
        Ok(index.topics())
    }

    /// Walks the records once: the index of what the bag holds, and notes on damage.
    fn scan(path: &Path, accept_damaged: bool, cap: usize) -> Result<(std::fs::File, Index, Vec<String>)> {
        let bad = |m: String| Error::bad_input(path, m);
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, "cannot open bag", e))?;
        let size = file.metadata().map_err(|e| Error::io(path, "cannot open bag", e))?.len();
        let read = |at: u64, n: usize| read_at(&file, at, n).map_err(|e| Error::io(path, "cannot read bag", e));
        if size < 8 || read(0, 8)? != MAGIC {
            return Err(bad("not an MCAP file (it does not start with the MCAP magic bytes)".into()));
        }
        let mut index = Index::default();
        let mut notes = Vec::new();
        let mut pos = 8u64;
        let mut complete = false;
        while pos < size {
            if size - pos < 9 {
                if size - pos == 8 && read(pos, 8)? == MAGIC {
                    complete = true;
                    break;
                }
                let m = format!("the bag is cut short: {} stray bytes at byte {pos}", size - pos);
                if accept_damaged {
                    notes.push(m);
                    break;
                }
                return Err(bad(format!("{m}; --accept-damaged reads the records before them")));
            }
            let head = read(pos, 9)?;
            let opcode = head[0];
            let len = le_u64(&head[1..]);
            let Some(end) = (pos + 9).checked_add(len).filter(|&e| e <= size) else {
                let m = format!(
                    "the bag is cut short: the record at byte {pos} (opcode 0x{opcode:02x}) claims {len} bytes but the file ends {} bytes later",
                    size - pos - 9
                );
                if accept_damaged {
                    notes.push(m);
                    break;
                }
                return Err(bad(format!("{m}; --accept-damaged reads the records before it")));
            };
            let body = || -> Result<Vec<u8>> {
                let n = usize::try_from(len).ok().filter(|&n| n <= cap).ok_or_else(|| {
                    bad(format!("the record at byte {pos} is {len} bytes, over the {cap}-byte limit cairn reads"))
                })?;
                read(pos + 9, n)
            };
            match opcode {
                op::SCHEMA | op::CHANNEL => index.definition(opcode, &body()?),
                op::MESSAGE => {
                    if let Some((h, msg)) = message_record(&body()?) {
                        index.message(&h, msg, Loc::Direct { offset: pos });
                    }
                }
                op::CHUNK => {
                    let mut record = head.clone();
                    record.extend_from_slice(&body()?);
                    // Schemas and channels may be defined inside the chunk, before their messages.
                    chunk_records(&record, cap, |op, offset, body| match op {
                        op::SCHEMA | op::CHANNEL => index.definition(op, body),
                        op::MESSAGE => {
                            if let Some((h, msg)) = message_record(body) {
                                index.message(&h, msg, Loc::Chunk { chunk: pos, offset });
                            }
                        }
                        _ => {}
                    })
                    .map_err(|e| bad(format!("the chunk at byte {pos} does not read: {e}")))?;
                }
                // The summary section repeats what the data section said.
                op::DATA_END => {
                    complete = true;
                    break;
                }
                _ => {}
            }
            pos = end;
        }
        if !complete && notes.is_empty() {
            let m = "the bag ends without its data-end record (the recorder stopped before closing it)".to_string();
            if !accept_damaged {
                return Err(bad(format!("{m}; --accept-damaged reads what is there")));
            }
            notes.push(m);
        }
        Ok((file, index, notes))
    }
}

/// The side a topic's name gives (`left`/`right` as a path segment or word), if any.
fn side_of(topic: &str) -> Option<bool> {
    let words: Vec<String> = topic
        .split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(str::to_ascii_lowercase)
        .collect();
    let has = |ws: &[&str]| words.iter().any(|w| ws.contains(&w.as_str()));
    match (has(&["left", "l", "nlb", "nla"]), has(&["right", "r", "nrb", "nra"])) {
        (true, false) => Some(true),
        (false, true) => Some(false),
        _ => None,
    }
}

/// The name with its side word taken out, so a left and a right topic of one rig compare equal.
fn sideless(topic: &str) -> String {
    topic
        .split('/')
        .map(|seg| {
            let l = seg.to_ascii_lowercase();
            l.replace("left", "*").replace("right", "*")
        })
        .collect::<Vec<_>>()
        .join("/")
}

/// The camera-info topic that belongs with an image topic: the sibling `camera_info` of the
/// image's topic (`/cam/left/image_rect[/compressed]` → `/cam/left/camera_info`), else the one
/// whose messages are in the image's frame.
fn camera_info_for<'a>(
    image_topic: &str,
    frame_id: &str,
    infos: &'a [(String, Vec<ros::CameraInfoMsg>)],
) -> Option<&'a [ros::CameraInfoMsg]> {
    let base = image_topic.strip_suffix("/compressed").unwrap_or(image_topic);
    let parent = base.rsplit_once('/').map_or("", |(p, _)| p);
    let sibling = format!("{parent}/camera_info");
    infos
        .iter()
        .find(|(t, _)| *t == sibling)
        .or_else(|| {
            infos.iter().find(|(_, m)| !frame_id.is_empty() && m.first().is_some_and(|c| c.header.frame_id == frame_id))
        })
        .map(|(_, m)| m.as_slice())
}

/// The rectified pinhole of a camera info: `P` when it is set, else `K`.
fn pinhole(c: &ros::CameraInfoMsg) -> (f64, f64, f64, f64) {
    if c.p[0] == 0.0 { (c.k[0], c.k[4], c.k[2], c.k[5]) } else { (c.p[0], c.p[5], c.p[2], c.p[6]) }
}

impl Bag {
    #[allow(clippy::too_many_lines)] // one pass of choices, each with its message
    fn from_index(
        path: &Path,
        file: std::fs::File,
        mut index: Index,
        opts: &BagOptions,
        mut notes: Vec<String>,
    ) -> Result<Self> {
        let bad = |m: String| Error::bad_input(path, m);
        index.tf.finish();
        let topics = index.topics();
        for (topic, e) in &index.bad {
            notes.push(format!("messages on {topic} do not decode ({e}); they are ignored"));
        }
        // Image topics by name (a topic recorded on two channels is one topic).
        let mut images: BTreeMap<String, Vec<ImageRef>> = BTreeMap::new();
        for (id, refs) in std::mem::take(&mut index.images) {
            if let Some(c) = index.channels.get(&id) {
                images.entry(c.topic.clone()).or_default().extend(refs);
            }
        }
        for refs in images.values_mut() {
            refs.sort_by_key(|r| (r.stamp_ns, r.log_time));
        }
        let image_list = || {
            let names: Vec<&str> = images.keys().map(String::as_str).collect();
            if names.is_empty() { "none".to_string() } else { names.join(", ") }
        };
        let pick = |want: &str, flag: &str| -> Result<String> {
            if images.contains_key(want) {
                return Ok(want.to_string());
            }
            match topics.iter().find(|t| t.topic == want) {
                Some(t) if t.encoding != "cdr" => Err(bad(format!(
                    "{flag} {want} has message encoding '{}'; cairn reads ROS 2 (cdr) images",
                    t.encoding
                ))),
                Some(t) => Err(bad(format!(
                    "{flag} {want} carries {}, not sensor_msgs/msg/Image or CompressedImage (image topics: {})",
                    if t.schema.is_empty() { "messages without a schema" } else { &t.schema },
                    image_list()
                ))),
                None => Err(bad(format!("{flag} {want}: no such topic (image topics: {})", image_list()))),
            }
        };
        let (left_topic, right_topic) = match (&opts.left_topic, &opts.right_topic) {
            (Some(l), Some(r)) if r.is_empty() => (pick(l, "--left-topic")?, None),
            (Some(l), Some(r)) => (pick(l, "--left-topic")?, Some(pick(r, "--right-topic")?)),
            (l, r) => {
                let names: Vec<&String> = images.keys().collect();
                let lefts: Vec<&&String> = names.iter().filter(|n| side_of(n) == Some(true)).collect();
                let rights: Vec<&&String> = names.iter().filter(|n| side_of(n) == Some(false)).collect();
                let left = match l {
                    Some(l) => pick(l, "--left-topic")?,
                    None if names.len() == 1 => names[0].clone(),
                    None if lefts.len() == 1 => (*lefts[0]).clone(),
                    None if names.is_empty() => {
                        return Err(bad("no image topics (sensor_msgs/msg/Image or CompressedImage in cdr); --list shows what the bag holds".into()));
                    }
                    None => {
                        return Err(bad(format!(
                            "{} image topics and none is clearly the left camera: choose with --left-topic (and --right-topic) from {}",
                            names.len(),
                            image_list()
                        )));
                    }
                };
                let right = match r {
                    Some(r) if r.is_empty() => None,
                    Some(r) => Some(pick(r, "--right-topic")?),
                    None => {
                        let partners: Vec<&&String> =
                            rights.iter().copied().filter(|n| sideless(n) == sideless(&left)).collect();
                        match partners.as_slice() {
                            [one] => Some((**one).clone()),
                            [] if rights.len() == 1 && side_of(&left) == Some(true) => Some((*rights[0]).clone()),
                            [] => None,
                            _ => {
                                return Err(bad(format!(
                                    "more than one right camera for {left}: choose with --right-topic from {}",
                                    image_list()
                                )));
                            }
                        }
                    }
                };
                (left, right)
            }
        };
        if right_topic.as_deref() == Some(left_topic.as_str()) {
            return Err(bad(format!("the left and right topics are both {left_topic}")));
        }
        let lefts = images.remove(&left_topic).unwrap_or_default();
        let rights = right_topic.as_ref().and_then(|r| images.remove(r)).unwrap_or_default();

        // The frame ids of the cameras, from their first image.
        let mut cache = Vec::new();
        let mut frame_of = |r: Option<&ImageRef>| -> String {
            r.and_then(|r| Self::message_bytes(&file, r.loc, opts.max_record_bytes, &mut cache).ok())
                .and_then(|m| ros::read_header(&m).ok())
                .map(|h| h.frame_id)
                .unwrap_or_default()
        };
        let left_frame = frame_of(lefts.first());
        let right_frame = frame_of(rights.first());

        // The rig, for a pair.
        let mut infos: Vec<(String, Vec<ros::CameraInfoMsg>)> = index
            .camera_infos
            .iter()
            .filter_map(|(id, m)| index.channels.get(id).map(|c| (c.topic.clone(), m.clone())))
            .collect();
        infos.sort_by(|a, b| a.0.cmp(&b.0));
        let rig = match &right_topic {
            None => None,
            Some(right) => {
                let li = camera_info_for(&left_topic, &left_frame, &infos).and_then(<[_]>::first).ok_or_else(|| {
                    bad(format!(
                        "no sensor_msgs/msg/CameraInfo for {left_topic}: a stereo pair needs the left camera's K and P (looked for {}/camera_info)",
                        left_topic.strip_suffix("/compressed").unwrap_or(&left_topic).rsplit_once('/').map_or("", |(p, _)| p)
                    ))
                })?;
                let ri = camera_info_for(right, &right_frame, &infos).and_then(<[_]>::first).ok_or_else(|| {
                    bad(format!(
                        "no sensor_msgs/msg/CameraInfo for {right}: the baseline comes from the right camera's P"
                    ))
                })?;
                let (fx, fy, cx, cy) = pinhole(li);
                if !(fx.is_finite() && fx > 0.0 && fy.is_finite() && fy > 0.0) {
                    return Err(bad(format!(
                        "the CameraInfo of {left_topic} has focal length fx {fx}, fy {fy}: it must be positive"
                    )));
                }
                let rfx = pinhole(ri).0;
                if !(rfx.is_finite() && rfx > 0.0) {
                    return Err(bad(format!("the CameraInfo of {right} has focal length {rfx}: it must be positive")));
                }
                let baseline = -ri.p[3] / rfx;
                if !(baseline.is_finite() && baseline > 0.0) {
                    return Err(bad(format!(
                        "the CameraInfo of {right} gives no baseline (P[3] = {}; a rectified right camera has P[3] = -fx * baseline)",
                        ri.p[3]
                    )));
                }
                let mut rig = Rig::pinhole(li.width, li.height, fx, cx, cy, baseline);
                rig.fy = fy;
                rig.name = Some(format!("{left_topic} + {right}"));
                let cam = if left_frame.is_empty() { li.header.frame_id.clone() } else { left_frame.clone() };
                rig.rover_from_camera =
                    index.tf.lookup(&opts.base_frame, &cam, lefts.first().map_or(0, |r| r.stamp_ns));
                if rig.rover_from_camera.is_none() && !index.tf.is_empty() {
                    notes.push(format!(
                        "no transform from {} to the camera frame '{cam}' in /tf_static or /tf: hazards stay in the camera frame (--base-frame names the rover's frame)",
                        opts.base_frame
                    ));
                }
                Some(rig)
            }
        };

        // Poses: the world frame over the rover's, at each left stamp.
        let world = opts.world_frame.clone().unwrap_or_else(|| index.tf.root_of(&opts.base_frame));
        let has_poses = world != opts.base_frame && index.tf.moves(&world, &opts.base_frame);
        if let Some(w) = &opts.world_frame
            && !has_poses
        {
            notes.push(format!("no moving transform from {w} to {} in the bag: no world positions", opts.base_frame));
        }

        // Pairs, by nearest stamp within the tolerance; each right image used once.
        let mut frames = Vec::with_capacity(lefts.len());
        let mut used = vec![false; rights.len()];
        let mut unpaired_left = 0usize;
        for l in lefts {
            let right = if right_topic.is_some() {
                let i = rights.partition_point(|r| r.stamp_ns < l.stamp_ns);
                let best = [i.checked_sub(1), Some(i)]
                    .into_iter()
                    .flatten()
                    .filter(|&j| j < rights.len() && !used[j])
                    .min_by_key(|&j| (rights[j].stamp_ns - l.stamp_ns).abs())
                    .filter(|&j| (rights[j].stamp_ns - l.stamp_ns).abs() <= opts.pair_tolerance_ns);
                let Some(j) = best else {
                    unpaired_left += 1;
                    continue;
                };
                used[j] = true;
                Some(rights[j].clone())
            } else {
                None
            };
            let world_from_rover = if has_poses { index.tf.lookup(&world, &opts.base_frame, l.stamp_ns) } else { None };
            let name = ros::stamped(&left_topic, l.stamp_ns);
            frames.push(BagFrame {
                stamp_ns: l.stamp_ns,
                log_time_ns: l.log_time,
                name,
                left: l,
                right,
                world_from_rover,
            });
        }
        let unpaired_right = used.iter().filter(|u| !**u).count();
        if let Some(r) = &right_topic
            && unpaired_left + unpaired_right > 0
        {
            notes.push(format!(
                "{unpaired_left} image(s) on {left_topic} and {unpaired_right} on {r} have no partner within {:.1} ms and are left out",
                opts.pair_tolerance_ns as f64 / 1e6
            ));
        }
        if frames.is_empty() {
            return Err(bad(format!(
                "no frames: {left_topic} has no images{}",
                if right_topic.is_some() { " with a partner on the right topic" } else { "" }
            )));
        }
        Ok(Self {
            path: path.to_path_buf(),
            file,
            topics,
            left_topic,
            right_topic,
            camera_frame: left_frame,
            base_frame: opts.base_frame.clone(),
            world_frame: world,
            frames,
            rig,
            has_poses,
            notes,
            cache: Mutex::new(Vec::new()),
            max_record: opts.max_record_bytes,
        })
    }

    /// The bytes of the message at `loc`; `cache` keeps the last decompressed chunks.
    fn message_bytes(
        file: &std::fs::File,
        loc: Loc,
        cap: usize,
        cache: &mut ChunkCache,
    ) -> std::result::Result<Vec<u8>, String> {
        let record = |at: u64| -> std::result::Result<Vec<u8>, String> {
            let head = read_at(file, at, 9).map_err(|e| e.to_string())?;
            let n = usize::try_from(le_u64(&head[1..])).ok().filter(|&n| n <= cap).ok_or("the record is too large")?;
            let mut rec = head;
            rec.extend_from_slice(&read_at(file, at + 9, n).map_err(|e| e.to_string())?);
            Ok(rec)
        };
        match loc {
            Loc::Direct { offset } => {
                let rec = record(offset)?;
                message_record(&rec[9..])
                    .map(|(_, m)| m.to_vec())
                    .ok_or_else(|| "the message record does not parse".into())
            }
            Loc::Chunk { chunk, offset } => {
                let msgs = if let Some(i) = cache.iter().position(|(c, _)| *c == chunk) {
                    let hit = cache.remove(i);
                    let m = Arc::clone(&hit.1);
                    cache.push(hit);
                    m
                } else {
                    let mut msgs = HashMap::new();
                    chunk_records(&record(chunk)?, cap, |op, off, body| {
                        if op == op::MESSAGE
                            && let Some((_, m)) = message_record(body)
                        {
                            msgs.insert(off, m.to_vec());
                        }
                    })?;
                    let msgs = Arc::new(msgs);
                    if cache.len() >= CHUNK_CACHE {
                        cache.remove(0);
                    }
                    cache.push((chunk, Arc::clone(&msgs)));
                    msgs
                };
                msgs.get(&offset).cloned().ok_or_else(|| "the message is not in its chunk".into())
            }
        }
    }

    fn read(&self, loc: Loc) -> std::result::Result<Vec<u8>, String> {
        let mut cache = self.cache.lock().unwrap_or_else(PoisonError::into_inner);
        Self::message_bytes(&self.file, loc, self.max_record, &mut cache)
    }

    /// True for a stereo bag.
    #[must_use]
    pub fn is_stereo(&self) -> bool {
        self.right_topic.is_some()
    }

    /// Frame `i`'s images: left, and right for a pair. The error names the topic and stamp.
    pub fn images(&self, i: usize, limits: LoadLimits) -> Result<(LoadedImage, Option<LoadedImage>)> {
        let f = self.frames.get(i).ok_or_else(|| {
            Error::bad_input(&self.path, format!("there is no frame {i}: the bag has {}", self.frames.len()))
        })?;
        let left = self.image(&f.left, &self.left_topic, limits)?;
        let right = match (&f.right, &self.right_topic) {
            (Some(r), Some(t)) => Some(self.image(r, t, limits)?),
            _ => None,
        };
        Ok((left, right))
    }

    fn image(&self, r: &ImageRef, topic: &str, limits: LoadLimits) -> Result<LoadedImage> {
        let at = ros::stamped(topic, r.stamp_ns);
        let frame_err = |m: String| Error::Frame { path: self.path.clone(), message: format!("{at}: {m}") };
        let msg = self.read(r.loc).map_err(frame_err)?;
        if r.compressed {
            let (_, format, data) = ros::compressed_image(&msg).map_err(frame_err)?;
            let f = format.to_ascii_lowercase();
            if ["h264", "h265", "hevc", "av1", "vp9"].iter().any(|v| f.contains(v)) {
                return Err(frame_err(format!(
                    "compressed format '{format}' is video; cairn reads JPEG and PNG images"
                )));
            }
            // The decoder names the source: the bag and the message.
            let name = PathBuf::from(format!("{}:{at}", self.path.display()));
            decode_rgb(&name, data, limits)
        } else {
            ros::raw_image(&msg).and_then(|img| img.to_loaded(limits)).map_err(frame_err)
        }
    }
}

#[cfg(test)]
mod tests;
