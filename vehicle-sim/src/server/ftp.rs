//! MAVLink FTP (FILE_TRANSFER_PROTOCOL): this vehicle has no file system, so every request gets
//! a NAK at once (MAVProxy and QGroundControl then fall back to the plain PARAM protocol instead
//! of waiting for a timeout).

use mavlink::dialects::common::FILE_TRANSFER_PROTOCOL_DATA;

/// FTP opcode of a negative acknowledgement.
const NAK: u8 = 129;
/// FTP error codes.
const ERR_FAIL: u8 = 1;
const ERR_UNKNOWN_COMMAND: u8 = 7;
const ERR_FILE_NOT_FOUND: u8 = 10;

/// The NAK answering request `m`, addressed to its sender.
pub fn nak(
    m: &FILE_TRANSFER_PROTOCOL_DATA,
    target_system: u8,
    target_component: u8,
) -> FILE_TRANSFER_PROTOCOL_DATA {
    let req = &m.payload;
    let seq = u16::from_le_bytes([req[0], req[1]]).wrapping_add(1);
    let opcode = req[3];
    let error = match opcode {
        1..=3 => ERR_FAIL,                   // terminate / reset sessions / list directory
        4 | 6 | 7 | 9 => ERR_FILE_NOT_FOUND, // open RO, create, write, open WO
        _ => ERR_UNKNOWN_COMMAND,
    };
    let mut payload = [0u8; 251];
    payload[0..2].copy_from_slice(&seq.to_le_bytes());
    payload[2] = req[2]; // session
    payload[3] = NAK;
    payload[4] = 1; // size
    payload[5] = opcode; // req_opcode
    payload[12] = error;
    FILE_TRANSFER_PROTOCOL_DATA {
        target_network: 0,
        target_system,
        target_component,
        payload,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_directory_gets_a_fail_nak_with_the_next_sequence() {
        let mut payload = [0u8; 251];
        payload[0..2].copy_from_slice(&41u16.to_le_bytes());
        payload[2] = 3; // session
        payload[3] = 3; // list directory
        let req = FILE_TRANSFER_PROTOCOL_DATA {
            target_network: 0,
            target_system: 1,
            target_component: 1,
            payload,
        };
        let r = nak(&req, 255, 190);
        assert_eq!(u16::from_le_bytes([r.payload[0], r.payload[1]]), 42);
        assert_eq!((r.payload[2], r.payload[3], r.payload[5]), (3, NAK, 3));
        assert_eq!(r.payload[12], ERR_FAIL);
        assert_eq!((r.target_system, r.target_component), (255, 190));
    }
}
