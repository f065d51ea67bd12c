//! What a protocol handler is handed besides its own state ([`Io`]: the vehicle, the link, the
//! data folder, who the vehicle is), and the two ways the run loop lends its fields one by one
//! (`io!`, `context!`), so a handler's own field can be borrowed beside them.

use super::messages::{self, Context};
use super::storage::Storage;
use crate::home::Home;
use crate::vehicle::Vehicle;
use mavlink::dialects::common::{MavMessage, MavSeverity};
use protocol::link::Link;

/// What a protocol handler is handed besides its own state: the vehicle it acts on, the link
/// it answers on, the data folder that keeps what changes, and who the vehicle is.
pub(crate) struct Io<'a> {
    /// The vehicle.
    pub vehicle: &'a mut Vehicle,
    /// The link.
    pub link: &'a mut Link,
    /// The data folder.
    pub storage: &'a mut Storage,
    /// Home (the local origin).
    pub home: Home,
    /// Our system id.
    pub system_id: u8,
}

impl Io<'_> {
    /// A STATUSTEXT to everyone.
    pub fn say(&mut self, severity: MavSeverity, text: &str) {
        say(self.link, severity, text);
    }

    /// Message `id` of the vehicle now, if it produces it.
    pub fn build(&self, id: u32) -> Option<MavMessage> {
        messages::build(
            id,
            &Context {
                vehicle: self.vehicle,
                home: self.home,
                system_id: self.system_id,
                link: self.link.stats(),
            },
        )
    }
}

/// A STATUSTEXT to everyone on `link`.
pub fn say(link: &mut Link, severity: MavSeverity, text: &str) {
    link.send(&messages::statustext(severity, text));
}

/// The [`Io`] of a server, its fields borrowed one by one (so a handler field can be borrowed
/// beside it).
macro_rules! io {
    ($s:ident) => {
        $crate::server::io::Io {
            vehicle: &mut $s.vehicle,
            link: &mut $s.link,
            storage: &mut $s.storage,
            home: $s.config.home,
            system_id: $s.config.system_id,
        }
    };
}
pub(crate) use io;

/// The [`Context`] the message builders read, of a server's fields one by one.
macro_rules! context {
    ($s:ident) => {
        $crate::server::messages::Context {
            vehicle: &$s.vehicle,
            home: $s.config.home,
            system_id: $s.config.system_id,
            link: $s.link.stats(),
        }
    };
}
pub(crate) use context;
