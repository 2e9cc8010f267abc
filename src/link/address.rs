//! Link address strings in the MAVLink tools' syntax: `udpin:HOST:PORT`, `udpout:HOST:PORT`,
//! `tcpin:HOST:PORT`, `tcpout:HOST:PORT`, `serial:PORT:BAUD`. Parsing checks the syntax only;
//! a host name is resolved when the link opens (and again at each reopen), so loading a
//! configuration never waits on DNS.

use std::net::SocketAddr;

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkAddress {
    UdpIn(HostPort),
    UdpOut(HostPort),
    TcpIn(HostPort),
    TcpOut(HostPort),
    Serial { port: String, baud: u32 },
}

/// A network peer as written: an IP address or a host name, and a port.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HostPort {
    /// Without brackets for IPv6 literals.
    pub host: String,
    pub port: u16,
}

impl HostPort {
    /// The address itself when the host is an IP literal (no name to resolve).
    pub fn literal(&self) -> Option<SocketAddr> {
        let ip: std::net::IpAddr = self.host.parse().ok()?;
        Some(SocketAddr::new(ip, self.port))
    }
}

impl From<SocketAddr> for HostPort {
    fn from(a: SocketAddr) -> Self {
        Self {
            host: a.ip().to_string(),
            port: a.port(),
        }
    }
}

impl std::fmt::Display for HostPort {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.literal() {
            Some(a) => write!(f, "{a}"),
            None => write!(f, "{}:{}", self.host, self.port),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AddressError {
    #[error("link '{0}': expected KIND:HOST:PORT with KIND one of udpin, udpout, tcpin, tcpout, or serial:PORT:BAUD")]
    Syntax(String),
    #[error("link '{0}': the baud rate must be a positive number")]
    Baud(String),
}

impl LinkAddress {
    pub fn parse(s: &str) -> Result<Self, AddressError> {
        let (kind, rest) = s
            .split_once(':')
            .ok_or_else(|| AddressError::Syntax(s.to_owned()))?;
        let sock = || -> Result<HostPort, AddressError> {
            let syntax = || AddressError::Syntax(s.to_owned());
            let (host, port) = rest.rsplit_once(':').ok_or_else(syntax)?;
            let host = host.trim_start_matches('[').trim_end_matches(']');
            let port: u16 = port.parse().map_err(|_| syntax())?;
            let name_ok = |c: char| c.is_ascii_alphanumeric() || "-._:".contains(c);
            if host.is_empty() || !host.chars().all(name_ok) {
                return Err(syntax());
            }
            Ok(HostPort {
                host: host.to_owned(),
                port,
            })
        };
        match kind {
            "udpin" => Ok(LinkAddress::UdpIn(sock()?)),
            "udpout" | "udp" => Ok(LinkAddress::UdpOut(sock()?)),
            "tcpin" => Ok(LinkAddress::TcpIn(sock()?)),
            "tcpout" | "tcp" => Ok(LinkAddress::TcpOut(sock()?)),
            "serial" => {
                let (port, baud) = rest
                    .rsplit_once(':')
                    .ok_or_else(|| AddressError::Syntax(s.to_owned()))?;
                let baud: u32 = baud
                    .parse()
                    .ok()
                    .filter(|b| *b > 0)
                    .ok_or_else(|| AddressError::Baud(s.to_owned()))?;
                if port.is_empty() {
                    return Err(AddressError::Syntax(s.to_owned()));
                }
                Ok(LinkAddress::Serial {
                    port: port.to_owned(),
                    baud,
                })
            }
            _ => Err(AddressError::Syntax(s.to_owned())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(s: &str) -> HostPort {
        s.parse::<SocketAddr>().unwrap().into()
    }

    #[test]
    fn host_names_are_kept_for_the_link_to_resolve() {
        // No DNS at parse time: a name that resolves nowhere still parses.
        let a = LinkAddress::parse("udpout:vehicle-7.invalid:14550").unwrap();
        assert_eq!(
            a,
            LinkAddress::UdpOut(HostPort {
                host: "vehicle-7.invalid".into(),
                port: 14550
            })
        );
        let v6 = LinkAddress::parse("udpin:[::1]:14550").unwrap();
        assert_eq!(v6, LinkAddress::UdpIn(addr("[::1]:14550")));
        assert!(LinkAddress::parse("udpin:bad host:1").is_err());
    }

    #[test]
    fn parses_every_kind_and_rejects_nonsense() {
        assert_eq!(
            LinkAddress::parse("udpin:0.0.0.0:14550"),
            Ok(LinkAddress::UdpIn(addr("0.0.0.0:14550")))
        );
        assert_eq!(
            LinkAddress::parse("udpout:127.0.0.1:14550"),
            Ok(LinkAddress::UdpOut(addr("127.0.0.1:14550")))
        );
        assert_eq!(
            LinkAddress::parse("tcpout:127.0.0.1:5760"),
            Ok(LinkAddress::TcpOut(addr("127.0.0.1:5760")))
        );
        assert_eq!(
            LinkAddress::parse("tcpin:127.0.0.1:5760"),
            Ok(LinkAddress::TcpIn(addr("127.0.0.1:5760")))
        );
        assert_eq!(
            LinkAddress::parse("serial:/dev/ttyUSB0:57600"),
            Ok(LinkAddress::Serial {
                port: "/dev/ttyUSB0".into(),
                baud: 57600
            })
        );
        assert!(matches!(
            LinkAddress::parse("serial:/dev/ttyUSB0:fast"),
            Err(AddressError::Baud(_))
        ));
        assert!(matches!(
            LinkAddress::parse("udpin:14550"),
            Err(AddressError::Syntax(_))
        ));
        assert!(matches!(
            LinkAddress::parse("carrier-pigeon:1.2.3.4:5"),
            Err(AddressError::Syntax(_))
        ));
        assert!(matches!(
            LinkAddress::parse("udpin:127.0.0.1:99999"),
            Err(AddressError::Syntax(_))
        ));
    }
}
