//! Sending: our headers and sequence, one frame a datagram or a batch per address, signing,
//! the `.tlog`; nothing allocates once the buffers have grown.

use super::*;

impl Link {
    /// Batching on: what [`Self::send`] and [`Self::send_raw`] address to everyone is queued and
    /// goes out as one datagram per address at [`Self::flush`] (or when the next frame would take
    /// it past [`MAX_BATCH_BYTES`]), as PX4's MAVLink module sends a loop's messages. Off: one
    /// frame a datagram, for a tool that reads only the first frame of a datagram.
    pub fn set_batching(&mut self, on: bool) {
        if !on {
            self.flush();
        }
        self.batch = on.then(|| Batch {
            bytes: Vec::with_capacity(MAX_BATCH_BYTES),
            frames: 0,
        });
    }

    /// Sends the queued batch (nothing when batching is off or nothing is queued).
    pub fn flush(&mut self) {
        let Some(batch) = &mut self.batch else {
            return;
        };
        if batch.frames == 0 {
            return;
        }
        for addr in self.peers.broadcast(&self.config.remotes, Instant::now()) {
            if Self::send_datagram(&self.raw, &mut self.stats, &batch.bytes, addr) {
                self.stats.frames_out += batch.frames - 1;
            }
        }
        batch.bytes.clear();
        batch.frames = 0;
    }

    /// The header of our next frame (advancing our sequence number).
    pub fn next_header(&mut self) -> MavHeader {
        let header = MavHeader {
            system_id: self.config.system_id as u32,
            component_id: self.config.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        header
    }

    /// Sends a frame we encoded ourselves (with [`Self::next_header`]) to one address, recorded
    /// in the `.tlog` like any frame we send.
    pub fn send_encoded_to(&mut self, addr: SocketAddr, frame: &[u8]) {
        self.flush();
        let signed;
        let frame = match &mut self.signing {
            Some(s) => {
                signed = s.sign_frame(frame);
                &signed[..]
            }
            None => frame,
        };
        if let Some(t) = &self.tlog {
            t.record(frame);
        }
        Self::send_datagram(&self.raw, &mut self.stats, frame, addr);
    }

    /// Encodes a message as one MAVLink 2 frame from us (advancing our sequence number).
    pub fn encode(&mut self, message: &MavMessage) -> Vec<u8> {
        let mut buf = Vec::with_capacity(MAX_FRAME);
        self.encode_into(message, &mut buf);
        buf
    }

    /// Appends `message` as one MAVLink 2 frame from us to `buf` (signed when signing is on),
    /// recorded in the `.tlog`. Allocates nothing unsigned.
    fn encode_into(&mut self, message: &MavMessage, buf: &mut Vec<u8>) {
        let header = self.next_header();
        let start = buf.len();
        match &mut self.signing {
            Some(s) => buf.extend_from_slice(&s.encode(header, message)),
            None => {
                // Writing to a Vec cannot fail.
                let _ = mavlink::write_v2_msg(buf, header, message);
            }
        }
        if let Some(t) = &self.tlog {
            t.record(&buf[start..]);
        }
    }

    /// Sends a message to every peer and every remote (each address once); queued while
    /// batching.
    pub fn send(&mut self, message: &MavMessage) {
        if self.batch.is_some() {
            self.make_room();
            let mut batch = self.batch.take().unwrap_or_default();
            self.encode_into(message, &mut batch.bytes);
            batch.frames += 1;
            self.batch = Some(batch);
            return;
        }
        let mut tx = std::mem::take(&mut self.tx);
        tx.clear();
        self.encode_into(message, &mut tx);
        self.send_everyone(&tx);
        self.tx = tx;
    }

    /// Flushes the batch if one more frame might not fit.
    fn make_room(&mut self) {
        if self
            .batch
            .as_ref()
            .is_some_and(|b| b.bytes.len() + MAX_FRAME > MAX_BATCH_BYTES)
        {
            self.flush();
        }
    }

    /// Sends a message to one address (after anything queued, so order is kept).
    pub fn send_to(&mut self, addr: SocketAddr, message: &MavMessage) {
        self.flush();
        let mut tx = std::mem::take(&mut self.tx);
        tx.clear();
        self.encode_into(message, &mut tx);
        Self::send_datagram(&self.raw, &mut self.stats, &tx, addr);
        self.tx = tx;
    }

    /// Sends a message to everyone ([`Self::send`]) and to `addr` as well when it is not among
    /// them (a young peer's answer: the lockstep setpoint's), one frame either way.
    pub fn send_and_to(&mut self, addr: SocketAddr, message: &MavMessage) {
        if self
            .peers
            .in_broadcast(addr, Instant::now(), &self.config.remotes)
        {
            self.send(message);
            return;
        }
        self.flush();
        let mut tx = std::mem::take(&mut self.tx);
        tx.clear();
        self.encode_into(message, &mut tx);
        self.send_everyone(&tx);
        Self::send_datagram(&self.raw, &mut self.stats, &tx, addr);
        self.tx = tx;
    }

    /// Sends raw bytes (a frame, or anything) to one address, alone in its datagram.
    pub fn send_raw_to(&mut self, addr: SocketAddr, bytes: &[u8]) {
        self.flush();
        Self::send_datagram(&self.raw, &mut self.stats, bytes, addr);
    }

    /// Sends an already encoded frame to every peer and remote; queued while batching.
    pub fn send_raw(&mut self, frame: &[u8]) {
        if self.batch.is_some() && frame.len() <= MAX_FRAME {
            self.make_room();
            if let Some(b) = &mut self.batch {
                b.bytes.extend_from_slice(frame);
                b.frames += 1;
            }
            return;
        }
        self.flush();
        self.send_everyone(frame);
    }

    fn send_everyone(&mut self, datagram: &[u8]) {
        for addr in self.peers.broadcast(&self.config.remotes, Instant::now()) {
            Self::send_datagram(&self.raw, &mut self.stats, datagram, addr);
        }
    }

    /// One datagram to `addr`, counted as one frame out (true) or a send error.
    fn send_datagram(
        socket: &std::net::UdpSocket,
        stats: &mut LinkStats,
        datagram: &[u8],
        addr: SocketAddr,
    ) -> bool {
        match socket.send_to(datagram, addr) {
            Ok(_) => {
                stats.frames_out += 1;
                stats.datagrams_out += 1;
                true
            }
            Err(e) => {
                tracing::trace!("send to {addr}: {e}");
                stats.send_errors += 1;
                false
            }
        }
    }
}
