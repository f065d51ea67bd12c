//! Connection addresses (`udpin:`, `udpout:`, `tcpout:`, `serial:`): any text parses or is
//! refused; an accepted address prints as text that parses back to the same address.
#![no_main]

use libfuzzer_sys::fuzz_target;
use protocol::connection::Address;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(a) = text.parse::<Address>() {
        let again: Address = a.to_string().parse().expect("an address prints as a valid address");
        assert_eq!(again, a);
    }
});
