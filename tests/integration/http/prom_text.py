#!/usr/bin/python3
"""A strict reader of the Prometheus text exposition format 0.0.4, for tests.

prometheus_client's parser (Debian's python3-prometheus-client) accepts what a
scraper accepts; it does not refuse a family split in two, a sample before its
TYPE line, a duplicated series, a counter going by another name or a histogram
whose buckets are not cumulative. parse() refuses all of those and returns the
samples, so a test can both validate the whole output and read its numbers.

    families = parse(text)   # {family name: Family}; raises FormatError
    families["sphered_modbus_requests_total"].samples
        -> {("sphered_modbus_requests_total", (("function", "0x04"),)): 12.0, ...}
"""
import math
import re

NAME = r"[a-zA-Z_:][a-zA-Z0-9_:]*"
LABEL_NAME = r"[a-zA-Z_][a-zA-Z0-9_]*"
# A label value: anything but an unescaped quote, backslash or newline.
LABEL_VALUE = r'(?:[^"\\\n]|\\["\\n])*'
HELP_RE = re.compile(rf"^# HELP ({NAME}) (.*)$")
TYPE_RE = re.compile(rf"^# TYPE ({NAME}) (counter|gauge|histogram|summary|untyped)$")
SAMPLE_RE = re.compile(rf"^({NAME})(?:\{{(.*)\}})? (\S+)(?: (-?\d+))?$")
LABEL_RE = re.compile(rf'({LABEL_NAME})="({LABEL_VALUE})"')
VALUE_RE = re.compile(r"^(?:[+-]?(?:\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?)|[+-]Inf|NaN)$")


class FormatError(Exception):
    pass


class Family:
    def __init__(self, name):
        self.name = name
        self.help = None
        self.type = None
        self.samples = {}  # (sample name, sorted label pairs) -> value


def _unescape(v):
    return re.sub(r"\\(.)", lambda m: "\n" if m.group(1) == "n" else m.group(1), v)


def _labels(text, lineno):
    if text is None:
        return ()
    pairs, pos = [], 0
    while pos < len(text):
        m = LABEL_RE.match(text, pos)
        if not m:
            raise FormatError(f"line {lineno}: bad label set {{{text}}}")
        pairs.append((m.group(1), _unescape(m.group(2))))
        pos = m.end()
        if pos < len(text):
            if text[pos] != ",":
                raise FormatError(f"line {lineno}: labels not separated by ',': {{{text}}}")
            pos += 1
    names = [n for n, _ in pairs]
    if len(set(names)) != len(names):
        raise FormatError(f"line {lineno}: a label appears twice: {{{text}}}")
    return tuple(sorted(pairs))


def _value(text, lineno):
    if not VALUE_RE.match(text):
        raise FormatError(f"line {lineno}: '{text}' is not a sample value")
    return float(text.replace("Inf", "inf").replace("NaN", "nan"))


def _family_of(sample, families_by_type):
    """The family a sample name belongs to (histograms add _bucket/_sum/_count)."""
    if sample in families_by_type:
        return sample
    for suffix in ("_bucket", "_sum", "_count"):
        base = sample[: -len(suffix)]
        if sample.endswith(suffix) and families_by_type.get(base) in ("histogram", "summary"):
            if suffix == "_bucket" and families_by_type[base] == "summary":
                continue
            return base
    return None


def parse(text):
    if not text.endswith("\n"):
        raise FormatError("the text does not end with a newline")
    families, order, current = {}, [], None
    types = {}
    for lineno, line in enumerate(text.split("\n")[:-1], 1):
        if line == "":
            raise FormatError(f"line {lineno}: empty line")
        if line.startswith("#"):
            m = HELP_RE.match(line) or TYPE_RE.match(line)
            if not m:
                if line.startswith("# HELP") or line.startswith("# TYPE"):
                    raise FormatError(f"line {lineno}: malformed metadata: {line}")
                continue  # a plain comment
            name = m.group(1)
            fam = families.get(name)
            if fam is None:
                fam = families[name] = Family(name)
                order.append(name)
            elif current is not fam:
                raise FormatError(f"line {lineno}: family {name} continues after another family started")
            if fam.samples:
                raise FormatError(f"line {lineno}: metadata of {name} after its samples")
            if line.startswith("# HELP"):
                if fam.help is not None:
                    raise FormatError(f"line {lineno}: second HELP for {name}")
                fam.help = m.group(2)
            else:
                if fam.type is not None:
                    raise FormatError(f"line {lineno}: second TYPE for {name}")
                fam.type = m.group(2)
                types[name] = fam.type
            current = fam
            continue
        m = SAMPLE_RE.match(line)
        if not m:
            raise FormatError(f"line {lineno}: not a sample line: {line!r}")
        sname, labels, value = m.group(1), _labels(m.group(2), lineno), _value(m.group(3), lineno)
        base = _family_of(sname, types)
        if base is None:
            raise FormatError(f"line {lineno}: sample {sname} has no TYPE line before it")
        fam = families[base]
        if fam is not current:
            raise FormatError(f"line {lineno}: sample {sname} outside its family's block")
        key = (sname, labels)
        if key in fam.samples:
            raise FormatError(f"line {lineno}: duplicate series {sname}{dict(labels)}")
        if fam.type == "counter" and not (value >= 0):
            raise FormatError(f"line {lineno}: counter {sname} is {value}")
        fam.samples[key] = value
    for name in order:
        fam = families[name]
        if fam.help is None or fam.type is None:
            raise FormatError(f"family {name} lacks its HELP or TYPE line")
        if fam.type == "counter" and not name.endswith("_total"):
            raise FormatError(f"counter {name} does not end in _total")
        if fam.type == "histogram":
            _check_histogram(fam)
    return families


def _check_histogram(fam):
    groups = {}
    for (sname, labels), v in fam.samples.items():
        rest = tuple(p for p in labels if p[0] != "le")
        g = groups.setdefault(rest, {"buckets": [], "sum": None, "count": None})
        if sname == fam.name + "_bucket":
            le = dict(labels).get("le")
            if le is None:
                raise FormatError(f"{sname} without an le label")
            g["buckets"].append((_value(le, 0), v))
        elif sname == fam.name + "_sum":
            g["sum"] = v
        elif sname == fam.name + "_count":
            g["count"] = v
        else:
            raise FormatError(f"histogram {fam.name} has a sample {sname}")
    for rest, g in groups.items():
        b = g["buckets"]
        if not b or b[-1][0] != math.inf:
            raise FormatError(f"histogram {fam.name}{dict(rest)}: no +Inf bucket last")
        if any(b[i][0] >= b[i + 1][0] for i in range(len(b) - 1)):
            raise FormatError(f"histogram {fam.name}{dict(rest)}: le bounds not increasing")
        if any(b[i][1] > b[i + 1][1] for i in range(len(b) - 1)):
            raise FormatError(f"histogram {fam.name}{dict(rest)}: buckets not cumulative")
        if g["count"] is None or g["sum"] is None or g["count"] != b[-1][1]:
            raise FormatError(f"histogram {fam.name}{dict(rest)}: _count missing or not the +Inf bucket")


def self_test():
    """Texts the reader must refuse, and one it must accept."""
    good = ('# HELP a_total A.\n# TYPE a_total counter\na_total{function="0x04"} 3\n'
            '# HELP h H.\n# TYPE h histogram\nh_bucket{le="0.1"} 1\nh_bucket{le="+Inf"} 2\nh_sum 0.3\nh_count 2\n'
            '# HELP g G.\n# TYPE g gauge\n')
    assert len(parse(good)["a_total"].samples) == 1
    bad = {
        "no newline at the end": good.rstrip("\n"),
        "sample before TYPE": "x_total 1\n# HELP x_total X.\n# TYPE x_total counter\n",
        "split family": good + 'a_total{function="0x03"} 1\n',
        "duplicate series": good.replace('a_total{function="0x04"} 3\n', 'a_total{function="0x04"} 3\n' * 2),
        "bad label quoting": good.replace('"0x04"', '0x04'),
        "counter name": "# HELP a A.\n# TYPE a counter\na 1\n",
        "negative counter": good.replace("} 3", "} -3"),
        "bad value": good.replace("} 3", "} three"),
        "not cumulative": good.replace('h_bucket{le="+Inf"} 2', 'h_bucket{le="+Inf"} 0'),
        "count mismatch": good.replace("h_count 2", "h_count 5"),
        "no HELP": "# TYPE b gauge\nb 1\n",
        "empty line": good + "\n",
    }
    for why, text in bad.items():
        try:
            parse(text)
        except FormatError:
            continue
        raise AssertionError(f"prom_text accepted a text with: {why}")
