//! Link address strings in the MAVLink tools' syntax: `udpin:HOST:PORT`, `udpout:HOST:PORT`,
//! `tcpin:HOST:PORT`, `tcpout:HOST:PORT`, `serial:PORT:BAUD`.

use std::net::{SocketAddr, ToSocketAddrs};

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkAddress {
    UdpIn(SocketAddr),
    UdpOut(SocketAddr),
    TcpIn(SocketAddr),
    TcpOut(SocketAddr),
    Serial { port: String, baud: u32 },
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AddressError {
    #[error("link '{0}': expected KIND:HOST:PORT with KIND one of udpin, udpout, tcpin, tcpout, or serial:PORT:BAUD")]
    Syntax(String),
    #[error("link '{0}': cannot resolve the address")]
    Resolve(String),
    #[error("link '{0}': the baud rate must be a positive number")]
    Baud(String),
}

impl LinkAddress {
    pub fn parse(s: &str) -> Result<Self, AddressError> {
        let (kind, rest) = s
            .split_once(':')
            .ok_or_else(|| AddressError::Syntax(s.to_owned()))?;
        let sock = || -> Result<SocketAddr, AddressError> {
            if rest
                .rsplit_once(':')
                .is_none_or(|(h, p)| h.is_empty() || p.parse::<u16>().is_err())
            {
                return Err(AddressError::Syntax(s.to_owned()));
            }
            rest.to_socket_addrs()
                .map_err(|_| AddressError::Resolve(s.to_owned()))?
                .next()
                .ok_or_else(|| AddressError::Resolve(s.to_owned()))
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

    #[test]
    fn parses_every_kind_and_rejects_nonsense() {
        assert_eq!(
            LinkAddress::parse("udpin:0.0.0.0:14550"),
            Ok(LinkAddress::UdpIn("0.0.0.0:14550".parse().unwrap()))
        );
        assert_eq!(
            LinkAddress::parse("udpout:127.0.0.1:14550"),
            Ok(LinkAddress::UdpOut("127.0.0.1:14550".parse().unwrap()))
        );
        assert_eq!(
            LinkAddress::parse("tcpout:127.0.0.1:5760"),
            Ok(LinkAddress::TcpOut("127.0.0.1:5760".parse().unwrap()))
        );
        assert_eq!(
            LinkAddress::parse("tcpin:127.0.0.1:5760"),
            Ok(LinkAddress::TcpIn("127.0.0.1:5760".parse().unwrap()))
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
