// The event schema, read from the server's exported JSON Schema (/schema.json, generated from
// events/schema.py): the client restates none of it. This module finds each event type's
// payload schema and current version, checks a payload against it before sending (the hub
// checks again), and exposes limits such as the brush radius range and the points per stroke.

export class EventSchema {
  constructor(doc) {
    this.doc = doc;
    this.versions = doc["x-current-versions"];
    this.payloads = new Map();
    for (const branch of doc.anyOf || doc.oneOf || []) {
      const env = this.resolve(branch);
      const type = env.properties.type.const;
      const version = env.properties.schema_version.const;
      if (version === this.versions[type]) {
        this.payloads.set(type, this.resolve(env.properties.payload));
      }
    }
  }

  static async load(url = "/schema.json") {
    const r = await fetch(url);
    if (!r.ok) throw new Error(`cannot load the event schema: HTTP ${r.status}`);
    return new EventSchema(await r.json());
  }

  resolve(node) {
    while (node && node.$ref) {
      const parts = node.$ref.replace(/^#\//, "").split("/");
      node = parts.reduce((o, p) => o[p], this.doc);
    }
    return node;
  }

  has(type) {
    return this.payloads.has(type);
  }

  // The schema of one payload property, e.g. field("split.stroke", "radius").
  field(type, name) {
    return this.resolve(this.payloads.get(type).properties[name]);
  }

  // The most points a stroke payload may carry.
  maxPoints(type) {
    return this.field(type, "points").maxItems;
  }

  // An envelope ready to send: {type, payload, event_id, schema_version}.
  envelope(type, payload) {
    const errors = this.check(type, payload);
    if (errors.length) throw new Error(`${type}: ${errors[0]}`);
    return { type, payload, event_id: crypto.randomUUID(), schema_version: this.versions[type] };
  }

  // A list of problems ("payload.radius: must be ≤ 512"), empty if the payload fits.
  check(type, payload) {
    if (!this.payloads.has(type)) return [`unknown event type ${type}`];
    const out = [];
    this.walk(this.payloads.get(type), payload, "payload", out);
    return out;
  }

  walk(schema, v, where, out) {
    schema = this.resolve(schema);
    if (schema.anyOf) {
      const ok = schema.anyOf.some((s) => {
        const o = [];
        this.walk(s, v, where, o);
        return o.length === 0;
      });
      if (!ok) out.push(`${where}: matches no allowed form`);
      return;
    }
    const t = schema.type;
    if (schema.const !== undefined && v !== schema.const) out.push(`${where}: must be ${schema.const}`);
    if (schema.enum && !schema.enum.includes(v)) out.push(`${where}: must be one of ${schema.enum}`);
    if (t === "number" || t === "integer") {
      if (typeof v !== "number" || !Number.isFinite(v)) return void out.push(`${where}: must be a number`);
      if (t === "integer" && !Number.isInteger(v)) out.push(`${where}: must be an integer`);
      if (schema.minimum !== undefined && v < schema.minimum) out.push(`${where}: must be ≥ ${schema.minimum}`);
      if (schema.maximum !== undefined && v > schema.maximum) out.push(`${where}: must be ≤ ${schema.maximum}`);
    } else if (t === "boolean") {
      if (typeof v !== "boolean") out.push(`${where}: must be true or false`);
    } else if (t === "string") {
      if (typeof v !== "string") return void out.push(`${where}: must be a string`);
      if (schema.maxLength !== undefined && v.length > schema.maxLength) out.push(`${where}: too long`);
    } else if (t === "array") {
      if (!Array.isArray(v)) return void out.push(`${where}: must be a list`);
      if (schema.minItems !== undefined && v.length < schema.minItems) out.push(`${where}: needs ≥ ${schema.minItems} items`);
      if (schema.maxItems !== undefined && v.length > schema.maxItems) out.push(`${where}: allows ≤ ${schema.maxItems} items`);
      if (schema.items) v.forEach((x, i) => this.walk(schema.items, x, `${where}[${i}]`, out));
    } else if (t === "object") {
      if (typeof v !== "object" || v === null || Array.isArray(v)) return void out.push(`${where}: must be an object`);
      for (const r of schema.required || []) if (!(r in v)) out.push(`${where}.${r}: missing`);
      const props = schema.properties || {};
      for (const [k, x] of Object.entries(v)) {
        if (props[k]) this.walk(props[k], x, `${where}.${k}`, out);
        else if (schema.additionalProperties === false) out.push(`${where}.${k}: unknown field`);
      }
    }
  }
}
