//! Connection addresses in the syntax users know from pymavlink and rust-mavlink, and one
//! connection type over UDP (our [`Link`]), TCP or a serial port.
//!
//! - `udpin:HOST:PORT`: listen on HOST:PORT, answer every peer heard.
//! - `udpout:HOST:PORT`: send to HOST:PORT from an ephemeral port (and answer peers).
//! - `tcpout:HOST:PORT`: connect to a TCP server.
//! - `serial:DEV:BAUD`: a serial device (set to raw mode at BAUD with `stty`).

use crate::link::{Link, LinkConfig, LinkStats, Received};
use crate::tlog::Tlog;
use crate::wire::Item;
use crate::Error;
use mavlink::dialects::common::MavMessage;
use mavlink::MavHeader;
use std::net::{SocketAddr, ToSocketAddrs};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// A parsed connection address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Address {
    /// Listen here.
    UdpIn(SocketAddr),
    /// Send there.
    UdpOut(SocketAddr),
    /// Connect there.
    TcpOut(SocketAddr),
    /// Device path and baud rate.
    Serial(String, u32),
}

impl std::str::FromStr for Address {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Error> {
        let bad = |why: &str| Error::Address {
            address: s.to_string(),
            why: why.to_string(),
        };
        let (scheme, rest) = s.split_once(':').ok_or_else(|| bad("no scheme"))?;
        let resolve = |hp: &str| -> Result<SocketAddr, Error> {
            hp.to_socket_addrs()
                .map_err(|e| bad(&e.to_string()))?
                .next()
                .ok_or_else(|| bad("host did not resolve"))
        };
        match scheme {
            "udpin" => Ok(Address::UdpIn(resolve(rest)?)),
            "udpout" | "udp" => Ok(Address::UdpOut(resolve(rest)?)),
            "tcpout" | "tcp" => Ok(Address::TcpOut(resolve(rest)?)),
            "serial" => {
                let (dev, baud) = rest
                    .rsplit_once(':')
                    .ok_or_else(|| bad("serial needs DEV:BAUD"))?;
                let baud = baud.parse().map_err(|_| bad("baud rate is not a number"))?;
                if dev.is_empty() {
                    return Err(bad("empty device"));
                }
                Ok(Address::Serial(dev.to_string(), baud))
            }
            _ => Err(bad("unknown scheme")),
        }
    }
}

impl Address {
    /// The same address `offset` ports on (a swarm's vehicle `offset`: `udpout:127.0.0.1:14580`
    /// -> `:14583` for 3). Serial devices have no ports: an error.
    pub fn with_port_offset(&self, offset: u16) -> Result<Self, Error> {
        let shift = |a: &SocketAddr| -> Result<SocketAddr, Error> {
            let port = a.port().checked_add(offset).ok_or_else(|| Error::Address {
                address: self.to_string(),
                why: format!("port {} + {offset} is past 65535", a.port()),
            })?;
            Ok(SocketAddr::new(a.ip(), port))
        };
        Ok(match self {
            Address::UdpIn(a) => Address::UdpIn(shift(a)?),
            Address::UdpOut(a) => Address::UdpOut(shift(a)?),
            Address::TcpOut(a) => Address::TcpOut(shift(a)?),
            Address::Serial(..) if offset == 0 => self.clone(),
            Address::Serial(..) => {
                return Err(Error::Address {
                    address: self.to_string(),
                    why: "a serial device has no ports to count a swarm from".into(),
                })
            }
        })
    }
}

impl std::fmt::Display for Address {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Address::UdpIn(a) => write!(f, "udpin:{a}"),
            Address::UdpOut(a) => write!(f, "udpout:{a}"),
            Address::TcpOut(a) => write!(f, "tcpout:{a}"),
            Address::Serial(d, b) => write!(f, "serial:{d}:{b}"),
        }
    }
}

enum Transport {
    // Boxed: a Link holds its receive buffer state inline; one per connection.
    Udp(Box<Link>),
    Stream {
        reader: Box<dyn tokio::io::AsyncRead + Unpin + Send>,
        writer: Box<dyn tokio::io::AsyncWrite + Unpin + Send>,
        decoder: crate::wire::StreamDecoder,
        peer: SocketAddr,
    },
}

/// A MAVLink connection over any transport: send frames, receive decoded frames.
pub struct Connection {
    transport: Transport,
    system_id: u8,
    component_id: u8,
    sequence: u8,
    stats: LinkStats,
    tlog: Option<Tlog>,
    signing: Option<crate::signing::Signing>,
}

impl std::fmt::Debug for Connection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Connection(system {})", self.system_id)
    }
}

/// A serial device in raw mode at `baud` (set with `stty`), as a byte stream.
async fn serial(dev: &str, baud: u32) -> Result<Transport, Error> {
    let ok = std::process::Command::new("stty")
        .args(["-F", dev, &baud.to_string(), "raw", "-echo"])
        .status()
        .map_err(|e| Error::io(format!("serial:{dev}: stty"), e))?;
    if !ok.success() {
        return Err(Error::SerialSetup {
            device: dev.to_string(),
            baud,
        });
    }
    let file = tokio::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(dev)
        .await
        .map_err(|e| Error::io(format!("serial:{dev}"), e))?;
    let w = file
        .try_clone()
        .await
        .map_err(|e| Error::io(format!("serial:{dev}"), e))?;
    Ok(Transport::Stream {
        reader: Box::new(file),
        writer: Box::new(w),
        decoder: crate::wire::StreamDecoder::default(),
        peer: SocketAddr::from(([0, 0, 0, 0], 0)),
    })
}

impl Connection {
    /// Opens a connection as `system_id`/`component_id`.
    pub async fn open(address: &Address, system_id: u8, component_id: u8) -> Result<Self, Error> {
        let transport = match address {
            Address::UdpIn(a) => Transport::Udp(Box::new(
                Link::bind(LinkConfig {
                    bind: *a,
                    remotes: vec![],
                    system_id,
                    component_id,
                    max_peers: 8,
                })
                .await?,
            )),
            Address::UdpOut(a) => {
                let bind: SocketAddr = if a.is_ipv4() {
                    "0.0.0.0:0".parse().unwrap()
                } else {
                    "[::]:0".parse().unwrap()
                };
                Transport::Udp(Box::new(
                    Link::bind(LinkConfig {
                        bind,
                        remotes: vec![*a],
                        system_id,
                        component_id,
                        max_peers: 8,
                    })
                    .await?,
                ))
            }
            Address::TcpOut(a) => {
                let s = tokio::net::TcpStream::connect(a)
                    .await
                    .map_err(|e| Error::io(format!("tcpout:{a}"), e))?;
                let _ = s.set_nodelay(true);
                let (r, w) = s.into_split();
                Transport::Stream {
                    reader: Box::new(r),
                    writer: Box::new(w),
                    decoder: crate::wire::StreamDecoder::default(),
                    peer: *a,
                }
            }
            Address::Serial(dev, baud) => serial(dev, *baud).await?,
        };
        Ok(Self {
            transport,
            system_id,
            component_id,
            sequence: 0,
            stats: LinkStats::default(),
            tlog: None,
            signing: None,
        })
    }

    /// Signs everything sent from now on and accepts only signed frames.
    pub fn set_signing(&mut self, signing: crate::signing::Signing) {
        match &mut self.transport {
            Transport::Udp(l) => l.set_signing(signing),
            Transport::Stream { .. } => self.signing = Some(signing),
        }
    }

    /// What signing has rejected so far (`None` when signing is off).
    pub fn signing_stats(&self) -> Option<crate::signing::SigningStats> {
        match &self.transport {
            Transport::Udp(l) => l.signing_stats(),
            Transport::Stream { .. } => self.signing.as_ref().map(|s| s.stats),
        }
    }

    /// Records every frame received and sent from now on in `tlog`.
    pub fn set_tlog(&mut self, tlog: Tlog) {
        match &mut self.transport {
            Transport::Udp(l) => l.set_tlog(tlog),
            Transport::Stream { .. } => self.tlog = Some(tlog),
        }
    }

    /// Stops recording and closes the `.tlog` (flushed), returning its record count.
    pub fn close_tlog(&mut self) -> Result<Option<u64>, Error> {
        match &mut self.transport {
            Transport::Udp(l) => l.close_tlog(),
            Transport::Stream { .. } => self.tlog.take().map(Tlog::close).transpose(),
        }
    }

    /// Counters.
    pub fn stats(&self) -> LinkStats {
        match &self.transport {
            Transport::Udp(l) => l.stats(),
            Transport::Stream { .. } => self.stats,
        }
    }

    /// Our system id.
    pub fn system_id(&self) -> u8 {
        self.system_id
    }

    /// UDP: waits up to `spin` awake for a datagram ([`Link::spin_recv_into`]); true if one
    /// came, its frames in `out`. Streams: false at once (read them with [`Self::recv`]).
    pub fn spin_recv_into(&mut self, out: &mut Vec<Received>, spin: std::time::Duration) -> bool {
        match &mut self.transport {
            Transport::Udp(l) => l.spin_recv_into(out, spin),
            Transport::Stream { .. } => false,
        }
    }

    /// Receives the next batch of frames (possibly empty). Cancel-safe for UDP; for streams,
    /// bytes already read stay buffered.
    pub async fn recv(&mut self) -> Result<Vec<Received>, Error> {
        let mut out = Vec::new();
        self.recv_into(&mut out).await?;
        Ok(out)
    }

    /// [`Self::recv`] into `out` (cleared first; UDP allocates nothing once `out` has grown).
    pub async fn recv_into(&mut self, out: &mut Vec<Received>) -> Result<(), Error> {
        out.clear();
        match &mut self.transport {
            Transport::Udp(l) => {
                l.recv_into(out).await;
                Ok(())
            }
            Transport::Stream {
                reader,
                decoder,
                peer,
                ..
            } => {
                let mut chunk = [0u8; 4096];
                let n = reader
                    .read(&mut chunk)
                    .await
                    .map_err(|e| Error::io("read", e))?;
                if n == 0 {
                    return Err(Error::Closed);
                }
                decoder.push(&chunk[..n]);
                // Whole frames only; a partial one waits for the next read.
                while let Some(bytes) = decoder.next_frame() {
                    let Some(Item::Frame(f)) = crate::wire::scan_datagram(&bytes).next() else {
                        continue;
                    };
                    if let Some(s) = &mut self.signing {
                        use crate::signing::Verdict;
                        if matches!(s.verify(&f), Verdict::Unsigned | Verdict::BadSignature) {
                            continue;
                        }
                    }
                    if let Some(t) = &self.tlog {
                        t.record(f.bytes);
                    }
                    match f.decode() {
                        Ok(message) => {
                            self.stats.frames_in += 1;
                            out.push(Received {
                                header: f.header,
                                version: f.version,
                                message,
                                from: *peer,
                            });
                        }
                        Err(_) => self.stats.bad_frames += 1,
                    }
                }
                Ok(())
            }
        }
    }

    /// Sends a message (UDP: to the remote and every peer; stream: down the stream).
    pub async fn send(&mut self, message: &MavMessage) -> Result<(), Error> {
        match &mut self.transport {
            Transport::Udp(l) => {
                l.send(message);
                Ok(())
            }
            Transport::Stream { writer, .. } => {
                let header = MavHeader {
                    system_id: self.system_id as u32,
                    component_id: self.component_id,
                    sequence: self.sequence,
                };
                self.sequence = self.sequence.wrapping_add(1);
                let frame = match &mut self.signing {
                    Some(s) => s.encode(header, message),
                    None => {
                        let mut frame = Vec::with_capacity(300);
                        let _ = mavlink::write_v2_msg(&mut frame, header, message);
                        frame
                    }
                };
                if let Some(t) = &self.tlog {
                    t.record(&frame);
                }
                writer
                    .write_all(&frame)
                    .await
                    .map_err(|e| Error::io("write", e))?;
                self.stats.frames_out += 1;
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA};

    fn hb() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 7,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    #[test]
    fn parses_the_address_syntax() {
        assert_eq!(
            "udpin:0.0.0.0:14540".parse::<Address>().unwrap(),
            Address::UdpIn("0.0.0.0:14540".parse().unwrap())
        );
        assert_eq!(
            "udpout:127.0.0.1:14580".parse::<Address>().unwrap(),
            Address::UdpOut("127.0.0.1:14580".parse().unwrap())
        );
        assert_eq!(
            "tcpout:127.0.0.1:5760".parse::<Address>().unwrap(),
            Address::TcpOut("127.0.0.1:5760".parse().unwrap())
        );
        assert_eq!(
            "serial:/dev/ttyACM0:57600".parse::<Address>().unwrap(),
            Address::Serial("/dev/ttyACM0".into(), 57600)
        );
        for bad in [
            "",
            "udpin",
            "ftp:1.2.3.4:5",
            "udpin:nohost",
            "serial:/dev/x:fast",
            "serial::9600",
        ] {
            let e = bad.parse::<Address>().unwrap_err().to_string();
            assert!(e.contains("expected udpin"), "{bad}: {e}");
        }
    }

    #[tokio::test]
    async fn tcpout_frames_across_reads() {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let server = tokio::spawn(async move {
            let (mut s, _) = listener.accept().await.unwrap();
            let mut frame = Vec::new();
            let h = MavHeader {
                system_id: 1,
                component_id: 1,
                sequence: 0,
            };
            mavlink::write_v2_msg(&mut frame, h, &hb()).unwrap();
            let mut two = frame.clone();
            two.extend_from_slice(&frame);
            // One and a half frames, then the rest, then garbage and a frame.
            let cut = frame.len() + 5;
            s.write_all(&two[..cut]).await.unwrap();
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
            s.write_all(&two[cut..]).await.unwrap();
            s.write_all(b"garbage").await.unwrap();
            s.write_all(&frame).await.unwrap();
            let mut back = [0u8; 64];
            let n = s.read(&mut back).await.unwrap();
            n
        });
        let mut c = Connection::open(&Address::TcpOut(addr), 255, 190)
            .await
            .unwrap();
        let mut got = 0;
        while got < 3 {
            let frames = tokio::time::timeout(std::time::Duration::from_secs(2), c.recv())
                .await
                .unwrap()
                .unwrap();
            got += frames.len();
        }
        assert_eq!(got, 3);
        c.send(&hb()).await.unwrap();
        let n = server.await.unwrap();
        assert!(n > 10, "the server got our frame");
    }

    /// The offboard's side of signing (its receive path is this connection): the vehicle's
    /// signed frames are taken, a replay and a stale one are not, both counted.
    #[tokio::test]
    async fn a_signed_connection_rejects_a_replay_and_a_stale_frame() {
        use crate::signing::{wall_timestamp, Signing, SigningKey, NEW_STREAM_WINDOW};
        let key = SigningKey([5; 32]);
        let vehicle = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let to = vehicle.local_addr().unwrap();
        let mut c = Connection::open(&Address::UdpOut(to), 255, 191)
            .await
            .unwrap();
        c.set_signing(Signing::new(&key, 1));
        c.send(&hb()).await.unwrap();
        let mut buf = [0u8; 512];
        let (_, offboard) = vehicle.recv_from(&mut buf).unwrap();
        let h = MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        };
        let mut tx = Signing::new(&key, 0);
        let good = tx.encode(h, &hb());
        let mut old = Signing::new(&key, 2);
        let stale = old.encode_at(h, &hb(), wall_timestamp() - NEW_STREAM_WINDOW - 1000);
        let newer = tx.encode(h, &hb());
        for d in [&good, &good, &stale, &newer] {
            vehicle.send_to(d, offboard).unwrap();
        }
        let mut got = 0;
        while got < 2 {
            let frames = tokio::time::timeout(std::time::Duration::from_secs(2), c.recv())
                .await
                .unwrap()
                .unwrap();
            got += frames.len();
        }
        assert_eq!(got, 2, "the first and the newer");
        let stats = c.signing_stats().unwrap();
        assert_eq!(
            (stats.unsigned, stats.bad),
            (0, 2),
            "the replay and the stale one"
        );
    }
}
