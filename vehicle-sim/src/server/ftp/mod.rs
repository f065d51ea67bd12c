//! MAVLink FTP (FILE_TRANSFER_PROTOCOL) over the vehicle's data folder: [`protocol`] is the
//! server's state machine without I/O, [`sandbox`] the folder it serves and the checks that keep
//! every path inside it. A vehicle without a data folder (`--data-dir none`) has no files: every
//! request gets a NAK at once (MAVProxy and QGroundControl then fall back to the PARAM protocol
//! instead of waiting for a timeout).

pub mod protocol;
pub mod sandbox;

use mavlink::dialects::common::FILE_TRANSFER_PROTOCOL_DATA;
use protocol::{Error, Files, Ftp, Packet};

/// The FTP server of one vehicle: a session a peer, and its folder.
#[derive(Debug)]
pub struct FtpServer {
    sessions: super::sessions::PerPeer<Ftp>,
    files: Option<sandbox::Sandbox>,
}

impl FtpServer {
    /// Serves `dir` (none: no files).
    pub fn new(dir: Option<&std::path::Path>) -> Self {
        let files = dir.and_then(|d| match sandbox::Sandbox::new(d) {
            Ok(s) => Some(s),
            Err(e) => {
                tracing::warn!("FTP: {} not served: {e}", d.display());
                None
            }
        });
        Self {
            sessions: Default::default(),
            files,
        }
    }

    /// The replies to one request from `from`, in that peer's session, addressed to its
    /// sender.
    pub fn handle(
        &mut self,
        m: &FILE_TRANSFER_PROTOCOL_DATA,
        from: std::net::SocketAddr,
        (target_system, target_component): (u8, u8),
    ) -> Vec<FILE_TRANSFER_PROTOCOL_DATA> {
        let ftp = self.sessions.get_or(from, Ftp::new);
        let replies = match (Packet::decode(&m.payload), &mut self.files) {
            (Ok(req), Some(files)) => ftp.handle(&req, files),
            (Ok(req), None) => ftp.handle(&req, &mut NoFiles),
            (Err(e), _) => vec![nak_undecodable(&m.payload, e)],
        };
        replies
            .into_iter()
            .map(|p| FILE_TRANSFER_PROTOCOL_DATA {
                target_network: 0,
                target_system,
                target_component,
                payload: p.encode(),
            })
            .collect()
    }
}

/// A NAK for a payload whose header does not hold (a size past its end).
fn nak_undecodable(p: &[u8; 251], e: Error) -> Packet {
    let mut clean = *p;
    clean[4] = 0;
    let req = Packet::decode(&clean).expect("a size of 0 fits");
    protocol::nak(&req, e)
}

/// A vehicle with no data folder: nothing to list, read or write.
struct NoFiles;

impl Files for NoFiles {
    fn list(&mut self, _: &str) -> Result<Vec<protocol::Entry>, Error> {
        Err(Error::Fail)
    }
    fn size(&mut self, _: &str) -> Result<u64, Error> {
        Err(Error::FileNotFound)
    }
    fn read(&mut self, _: &str, _: u64, _: usize) -> Result<Vec<u8>, Error> {
        Err(Error::FileNotFound)
    }
    fn create(&mut self, _: &str) -> Result<(), Error> {
        Err(Error::FileNotFound)
    }
    fn open_write(&mut self, _: &str) -> Result<u64, Error> {
        Err(Error::FileNotFound)
    }
    fn write(&mut self, _: &str, _: u64, _: &[u8]) -> Result<(), Error> {
        Err(Error::FileNotFound)
    }
    fn truncate(&mut self, _: &str, _: u64) -> Result<(), Error> {
        Err(Error::FileNotFound)
    }
    fn remove_file(&mut self, _: &str) -> Result<(), Error> {
        Err(Error::FileNotFound)
    }
    fn create_dir(&mut self, _: &str) -> Result<(), Error> {
        Err(Error::FileNotFound)
    }
    fn remove_dir(&mut self, _: &str) -> Result<(), Error> {
        Err(Error::FileNotFound)
    }
    fn rename(&mut self, _: &str, _: &str) -> Result<(), Error> {
        Err(Error::FileNotFound)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PEER: std::net::SocketAddr =
        std::net::SocketAddr::new(std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST), 14550);

    fn request(seq: u16, opcode: u8, data: &[u8]) -> FILE_TRANSFER_PROTOCOL_DATA {
        let p = Packet {
            seq,
            session: 0,
            opcode,
            req_opcode: 0,
            burst_complete: false,
            offset: 0,
            data: data.to_vec(),
        };
        FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: 1,
            target_component: 1,
            payload: p.encode(),
        }
    }

    #[test]
    fn without_a_folder_every_request_gets_a_nak_with_the_next_sequence() {
        let mut s = FtpServer::new(None);
        let r = s.handle(&request(41, 3, b"/"), PEER, (255, 190));
        let p = Packet::decode(&r[0].payload).unwrap();
        assert_eq!(
            (p.seq, p.opcode, p.req_opcode, p.data.as_slice()),
            (42, 129, 3, &[1u8][..])
        );
        assert_eq!((r[0].target_system, r[0].target_component), (255, 190));
        let r = s.handle(&request(42, 4, b"/params.txt"), PEER, (255, 190));
        assert_eq!(Packet::decode(&r[0].payload).unwrap().data, [10]);
    }

    #[test]
    fn a_size_past_the_payload_is_an_invalid_data_size_nak() {
        let mut s = FtpServer::new(None);
        let mut m = request(7, 5, &[]);
        m.payload[4] = 250;
        let r = s.handle(&m, PEER, (1, 1));
        let p = Packet::decode(&r[0].payload).unwrap();
        assert_eq!((p.seq, p.opcode, p.data.as_slice()), (8, 129, &[3u8][..]));
    }
}
