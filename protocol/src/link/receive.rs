//! Receiving: one wake-up drains a burst, lockstep answers awaited awake, every datagram
//! scanned frame by frame ([`crate::wire`]), its sender noted in the peer table.

use super::*;

impl Link {
    /// Waits for one datagram and decodes every valid frame in it (possibly none). Never fails:
    /// socket errors and bad input are counted. Cancel-safe (the only await is the receive).
    pub async fn recv(&mut self) -> Vec<Received> {
        let mut out = Vec::new();
        self.recv_into(&mut out).await;
        out
    }

    /// [`Self::recv`] into `out` (cleared first), allocating nothing once `out` has grown to a
    /// datagram's frames; then every datagram already waiting on the socket is decoded too
    /// (at most [`MAX_DRAIN`]), so a burst costs one wake-up. Cancel-safe.
    pub async fn recv_into(&mut self, out: &mut Vec<Received>) {
        out.clear();
        match self.socket.recv_from(&mut self.rx).await {
            // Past the only await: nothing below can be cancelled half-way.
            Ok((n, from)) => {
                let rx = std::mem::take(&mut self.rx);
                self.decode_into(&rx[..n], from, Instant::now(), out);
                self.rx = rx;
            }
            Err(e) => {
                // ICMP port-unreachable from an earlier send surfaces here on some systems.
                tracing::trace!("recv error: {e}");
                self.stats.bad_datagrams += 1;
            }
        }
        self.drain_into(out, MAX_DRAIN - 1);
    }

    /// Waits for a datagram by polling the socket for up to `spin` without sleeping, then
    /// decodes it and what else is waiting into `out` (cleared first). True if one came. For a
    /// lockstep peer whose answer comes within microseconds: no wake-up from sleep (which
    /// costs tens of µs on a virtual machine) when both sides have a core.
    pub fn spin_recv_into(&mut self, out: &mut Vec<Received>, spin: std::time::Duration) -> bool {
        out.clear();
        let deadline = Instant::now() + spin;
        loop {
            if self.try_read_into(out) {
                self.drain_into(out, MAX_DRAIN - 1);
                return true;
            }
            if Instant::now() >= deadline {
                return false;
            }
            // Give the core to a runnable peer on it (a no-op when none waits).
            std::thread::yield_now();
        }
    }

    /// Decodes up to `max` datagrams already waiting on the socket into `out` (fewer once it
    /// holds [`MAX_FRAMES_PER_WAKE`] frames: a flood of many-frame datagrams cannot grow it).
    fn drain_into(&mut self, out: &mut Vec<Received>, max: usize) {
        for _ in 0..max {
            if out.len() >= MAX_FRAMES_PER_WAKE || !self.try_read_into(out) {
                break;
            }
        }
    }

    /// One datagram if one is waiting (a direct, non-blocking read), decoded into `out`.
    fn try_read_into(&mut self, out: &mut Vec<Received>) -> bool {
        match self.raw.recv_from(&mut self.rx) {
            Ok((n, from)) => {
                let rx = std::mem::take(&mut self.rx);
                self.decode_into(&rx[..n], from, Instant::now(), out);
                self.rx = rx;
                true
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => false,
            Err(e) => {
                tracing::trace!("recv error: {e}");
                self.stats.bad_datagrams += 1;
                true
            }
        }
    }

    /// Decodes a datagram and records its sender as a peer if it held a valid frame.
    pub fn decode(&mut self, datagram: &[u8], from: SocketAddr, now: Instant) -> Vec<Received> {
        let mut out = Vec::new();
        self.decode_into(datagram, from, now, &mut out);
        out
    }

    /// [`Self::decode`], appending to `out`.
    pub fn decode_into(
        &mut self,
        datagram: &[u8],
        from: SocketAddr,
        now: Instant,
        out: &mut Vec<Received>,
    ) {
        self.stats.datagrams_in += 1;
        let start = out.len();
        let mut valid = 0u64;
        for item in wire::scan_datagram(datagram).take(MAX_ITEMS_PER_DATAGRAM) {
            let f = match item {
                Item::Frame(f) => f,
                Item::Rejected { .. } => {
                    self.stats.rejected_frames += 1;
                    continue;
                }
                Item::Garbage { .. } | Item::Incomplete => continue,
            };
            let sender = ((f.header.system_id & 0xff) as u8, f.header.component_id);
            if sender == (self.config.system_id, self.config.component_id) {
                continue; // our own frame reflected back
            }
            if let Some(s) = &mut self.signing {
                use crate::signing::Verdict;
                if matches!(s.verify(&f), Verdict::Unsigned | Verdict::BadSignature) {
                    continue;
                }
            }
            valid += 1;
            if let Some(t) = &self.tlog {
                t.record(f.bytes);
            }
            match f.decode() {
                Ok(message) => out.push(Received {
                    header: f.header,
                    version: f.version,
                    message,
                    from,
                }),
                Err(e) => {
                    tracing::debug!("undecodable frame {} from {from}: {e}", f.message_id);
                    self.stats.bad_frames += 1;
                    if let Some((command, ts, tc)) = wire::command_of(&f) {
                        self.unknown_commands.push(UnknownCommand {
                            from,
                            sender,
                            command,
                            target: (ts, tc),
                        });
                    }
                }
            }
        }
        if valid == 0 {
            self.stats.bad_datagrams += 1;
        } else {
            self.stats.frames_in += (out.len() - start) as u64;
            let system_id = out.get(start).map_or(0, |r| r.sender().0);
            self.note_peer(from, system_id, now);
        }
    }

    fn note_peer(&mut self, addr: SocketAddr, system_id: u8, now: Instant) {
        match self.peers.note(addr, system_id, now, &self.config.remotes) {
            Noted::Known => {}
            Noted::Added { .. } => {
                tracing::info!("new peer {addr} (system {system_id})");
                self.stats.peers_added += 1;
                if self.greetings.len() < MAX_PENDING_GREETINGS && self.peers.greet(addr, now) {
                    self.greetings.push(addr);
                    self.stats.greetings += 1;
                }
            }
            Noted::Refused => self.stats.peers_refused += 1,
        }
    }
}
