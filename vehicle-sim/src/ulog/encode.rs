//! The ULog file format (PX4's flight log, version 1), written into a byte buffer: the file
//! header, then the definitions (flag bits, information, formats, parameters), then the data
//! (subscriptions, samples, logged text). Every message is `u16 size, u8 type, payload`, little
//! endian, packed. No I/O: the caller writes the bytes where it likes.
//!
//! A topic's format and its samples come from one function over [`Fields`] (see
//! [`super::topics`]), run once by a [`FormatOf`] to name the fields and then by a [`DataOf`]
//! for each sample, so the two cannot disagree.

/// The file's first 7 bytes, then the version.
pub const MAGIC: [u8; 7] = [0x55, 0x4c, 0x6f, 0x67, 0x01, 0x12, 0x35];
/// ULog version written.
pub const VERSION: u8 = 1;

/// What a topic function writes its fields through, in order (the names and types PX4's
/// messages use, so PX4's tools find them).
pub trait Fields {
    /// `uint64_t`.
    fn u64(&mut self, name: &str, v: u64);
    /// `uint32_t`.
    fn u32(&mut self, name: &str, v: u32);
    /// `uint8_t`.
    fn u8(&mut self, name: &str, v: u8);
    /// `bool`.
    fn bool(&mut self, name: &str, v: bool);
    /// `double`.
    fn f64(&mut self, name: &str, v: f64);
    /// `float` (written as f32).
    fn f32(&mut self, name: &str, v: f64);
    /// `float[N]`.
    fn f32s(&mut self, name: &str, v: &[f64]);
}

/// Collects a topic's format: `type name;` for each field.
#[derive(Debug, Default)]
pub struct FormatOf(pub String);

impl FormatOf {
    fn field(&mut self, ty: &str, name: &str) {
        self.0.push_str(ty);
        self.0.push(' ');
        self.0.push_str(name);
        self.0.push(';');
    }
}

impl Fields for FormatOf {
    fn u64(&mut self, name: &str, _: u64) {
        self.field("uint64_t", name);
    }
    fn u32(&mut self, name: &str, _: u32) {
        self.field("uint32_t", name);
    }
    fn u8(&mut self, name: &str, _: u8) {
        self.field("uint8_t", name);
    }
    fn bool(&mut self, name: &str, _: bool) {
        self.field("bool", name);
    }
    fn f64(&mut self, name: &str, _: f64) {
        self.field("double", name);
    }
    fn f32(&mut self, name: &str, _: f64) {
        self.field("float", name);
    }
    fn f32s(&mut self, name: &str, v: &[f64]) {
        self.field(&format!("float[{}]", v.len()), name);
    }
}

/// Writes a topic's sample: the fields' bytes, packed, little endian.
#[derive(Debug, Default)]
pub struct DataOf(pub Vec<u8>);

impl Fields for DataOf {
    fn u64(&mut self, _: &str, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, _: &str, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u8(&mut self, _: &str, v: u8) {
        self.0.push(v);
    }
    fn bool(&mut self, _: &str, v: bool) {
        self.0.push(u8::from(v));
    }
    fn f64(&mut self, _: &str, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, _: &str, v: f64) {
        self.0.extend_from_slice(&(v as f32).to_le_bytes());
    }
    fn f32s(&mut self, _: &str, v: &[f64]) {
        for x in v {
            self.0.extend_from_slice(&(*x as f32).to_le_bytes());
        }
    }
}

/// The severity of a logged text (`L`), as ULog writes it: ASCII '0' (emergency) to '7'
/// (debug), syslog's order, which is MAV_SEVERITY's.
pub fn log_level(mav_severity: u8) -> u8 {
    b'0' + mav_severity.min(7)
}

/// A ULog byte stream being built.
#[derive(Debug, Default)]
pub struct Encoder {
    out: Vec<u8>,
    /// Where each message (and the file header) begins in `out` (log streaming cuts the
    /// bytes into pieces that say where their first message starts).
    starts: Vec<usize>,
}

impl Encoder {
    /// The file header (started at `t0_us`, µs since boot) and the flag bits, which must come
    /// first: nothing appended, no incompatible feature.
    pub fn start(t0_us: u64) -> Self {
        let mut e = Self::default();
        e.starts.push(0);
        e.out.extend_from_slice(&MAGIC);
        e.out.push(VERSION);
        e.out.extend_from_slice(&t0_us.to_le_bytes());
        e.message(b'B', &[0u8; 40]);
        e
    }

    fn message(&mut self, kind: u8, payload: &[u8]) {
        // A message is at most 65535 bytes; ours are well under (a format, a sample).
        let size = u16::try_from(payload.len()).unwrap_or(u16::MAX);
        self.starts.push(self.out.len());
        self.out.extend_from_slice(&size.to_le_bytes());
        self.out.push(kind);
        self.out
            .extend_from_slice(&payload[..usize::from(size).min(payload.len())]);
    }

    fn keyed(&mut self, kind: u8, key: &str, value: &[u8]) {
        let key = &key.as_bytes()[..key.len().min(255)];
        let mut p = Vec::with_capacity(1 + key.len() + value.len());
        p.push(key.len() as u8);
        p.extend_from_slice(key);
        p.extend_from_slice(value);
        self.message(kind, &p);
    }

    /// An information string (`I`, `char[len] key`): `sys_name`, `ver_hw`, ...
    pub fn info_str(&mut self, key: &str, value: &str) {
        self.keyed(
            b'I',
            &format!("char[{}] {key}", value.len()),
            value.as_bytes(),
        );
    }

    /// An information integer (`I`, `uint32_t key`).
    pub fn info_u32(&mut self, key: &str, value: u32) {
        self.keyed(b'I', &format!("uint32_t {key}"), &value.to_le_bytes());
    }

    /// An information integer (`I`, `uint64_t key`).
    pub fn info_u64(&mut self, key: &str, value: u64) {
        self.keyed(b'I', &format!("uint64_t {key}"), &value.to_le_bytes());
    }

    /// A topic's format (`F`): `name:type field;...`.
    pub fn format(&mut self, name: &str, fields: &str) {
        self.message(b'F', format!("{name}:{fields}").as_bytes());
    }

    /// A `float` parameter (`P`).
    pub fn param_f32(&mut self, name: &str, value: f32) {
        self.keyed(b'P', &format!("float {name}"), &value.to_le_bytes());
    }

    /// An `int32_t` parameter (`P`).
    pub fn param_i32(&mut self, name: &str, value: i32) {
        self.keyed(b'P', &format!("int32_t {name}"), &value.to_le_bytes());
    }

    /// A subscription (`A`): topic `name`, instance 0, sampled as `msg_id`.
    pub fn subscribe(&mut self, msg_id: u16, name: &str) {
        let mut p = vec![0u8];
        p.extend_from_slice(&msg_id.to_le_bytes());
        p.extend_from_slice(name.as_bytes());
        self.message(b'A', &p);
    }

    /// A sample (`D`) of subscription `msg_id`.
    pub fn data(&mut self, msg_id: u16, sample: &[u8]) {
        let mut p = Vec::with_capacity(2 + sample.len());
        p.extend_from_slice(&msg_id.to_le_bytes());
        p.extend_from_slice(sample);
        self.message(b'D', &p);
    }

    /// A logged text (`L`) at `t_us` with `level` ([`log_level`]).
    pub fn text(&mut self, level: u8, t_us: u64, text: &str) {
        let mut p = vec![level];
        p.extend_from_slice(&t_us.to_le_bytes());
        p.extend_from_slice(text.as_bytes());
        self.message(b'L', &p);
    }

    /// The bytes built since the last call.
    pub fn take(&mut self) -> Vec<u8> {
        self.starts.clear();
        std::mem::take(&mut self.out)
    }

    /// The bytes built since the last call, and where in them each message begins.
    pub fn take_with_starts(&mut self) -> (Vec<u8>, Vec<usize>) {
        (
            std::mem::take(&mut self.out),
            std::mem::take(&mut self.starts),
        )
    }

    /// How many bytes are waiting.
    pub fn pending(&self) -> usize {
        self.out.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (type, payload) of each message from byte `i` on (16: after the file header).
    fn messages(b: &[u8], mut i: usize) -> Vec<(u8, Vec<u8>)> {
        let mut out = Vec::new();
        while i < b.len() {
            let n = usize::from(u16::from_le_bytes([b[i], b[i + 1]]));
            out.push((b[i + 2], b[i + 3..i + 3 + n].to_vec()));
            i += 3 + n;
        }
        assert_eq!(i, b.len(), "messages end on the last byte");
        out
    }

    #[test]
    fn the_header_is_the_magic_version_and_start_time_then_the_flag_bits() {
        let mut e = Encoder::start(272_000);
        let b = e.take();
        assert_eq!(&b[..7], b"ULog\x01\x12\x35");
        assert_eq!(b[7], 1);
        assert_eq!(u64::from_le_bytes(b[8..16].try_into().unwrap()), 272_000);
        let m = messages(&b, 16);
        assert_eq!(m, vec![(b'B', vec![0; 40])]);
    }

    #[test]
    fn a_topics_format_and_sample_come_from_one_function() {
        fn topic(f: &mut dyn Fields) {
            f.u64("timestamp", 5_000_000);
            f.f32s("q", &[1.0, 0.0, 0.0, 0.5]);
            f.bool("armed", true);
            f.f64("lat", 47.25);
        }
        let mut fm = FormatOf::default();
        topic(&mut fm);
        assert_eq!(fm.0, "uint64_t timestamp;float[4] q;bool armed;double lat;");
        let mut d = DataOf::default();
        topic(&mut d);
        assert_eq!(d.0.len(), 8 + 16 + 1 + 8);
        assert_eq!(&d.0[20..24], &0.5f32.to_le_bytes());
        assert_eq!(d.0[24], 1);
        assert_eq!(&d.0[25..], &47.25f64.to_le_bytes());
    }

    #[test]
    fn the_starts_are_the_header_and_each_message() {
        let mut e = Encoder::start(0);
        e.data(1, &[1, 2, 3]);
        let (b, starts) = e.take_with_starts();
        // The header (16), the flag bits (3 + 40), then the sample.
        assert_eq!(starts, [0, 16, 59]);
        assert_eq!(b[59 + 2], b'D');
        e.data(1, &[4]);
        assert_eq!(e.take_with_starts().1, [0], "counted from the last take");
    }

    #[test]
    fn keyed_messages_carry_their_type_in_the_key() {
        let mut e = Encoder::start(0);
        e.take();
        e.info_str("sys_name", "vehicle-sim");
        e.param_f32("MPC_XY_CRUISE", 5.0);
        e.param_i32("COM_RC_IN_MODE", 4);
        e.subscribe(3, "vehicle_attitude");
        e.data(3, &[9, 9]);
        e.text(log_level(6), 7, "Armed");
        let m = messages(&e.take(), 0);
        assert_eq!(m[0].0, b'I');
        assert_eq!(&m[0].1, b"\x11char[11] sys_namevehicle-sim");
        let key = b"float MPC_XY_CRUISE";
        assert_eq!(m[1].1[0] as usize, key.len());
        assert_eq!(&m[1].1[1..=key.len()], key);
        assert_eq!(&m[1].1[key.len() + 1..], &5.0f32.to_le_bytes());
        assert_eq!(&m[2].1[m[2].1.len() - 4..], &4i32.to_le_bytes());
        assert_eq!(m[3], (b'A', b"\x00\x03\x00vehicle_attitude".to_vec()));
        assert_eq!(m[4], (b'D', vec![3, 0, 9, 9]));
        assert_eq!(m[5].1[0], b'6');
        assert_eq!(&m[5].1[9..], b"Armed");
    }
}
